#pragma once
// Sensitivity report of a stored campaign. The campaign's spec is expanded again (expansion is
// deterministic) to recover the design the analysers need; the values come from the store.
#include <cstdint>
#include <string>
#include <vector>

#include "db/store.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"

namespace ss::campaign {

// {"oat": {METRIC: {FACTOR: {"levels", "mean", "std", "n", "effect", "noise_std",
//                            "within_noise"}}},
//  "morris": {METRIC: {FACTOR: {"mu", "mu_star", "mu_star_conf", "sigma"}}},
//  "sobol": {METRIC: {FACTOR: {"S1", "S1_conf", "ST", "ST_conf"}}},
//  "factorial": {METRIC: {FACTOR: {"levels", "mean", "main_effect", "effect", "noise_std",
//                                  "within_noise", "interaction_share"}}},   (full_factorial)
//  "regression": {METRIC: {FACTOR: {"SRC", "abs_SRC", "spearman", "R2"}}},  (lhs)
//  "noise": {METRIC: {"same_initial_state" | "new_generation" | "all": {"std", "runs", "points"},
//                     "generation_to_state_ratio"}}}
// with only the section the design supports, plus "noise" where the campaign has replicates,
// plus "notes" (a list of strings) when a metric could not be analysed (asked for but never
// reported, or points without a value). Noise by kind: at each replicated point its own run
// joins its same-initial-state replicates (spread of the integration alone) and, separately,
// its new-generation replicates (plus the spread of the random packing); pooled over points.
// Factorial noise: pooled replicate spread of the points (null without replicates).
// OAT noise: the standard deviation of every run at the reference point (its same-state and
// new-generation replicates together); within_noise = effect <= 2 noise_std, null when the
// reference has fewer than 2 values. Morris and Sobol use the mean of each point's replicates.
json campaign_report(db::Store& store, std::int64_t campaign_id);
json report_from_rows(const CampaignPlan& plan, const std::vector<db::MetricRow>& rows);

// The report as ranked text tables: factors by effect, mu_star or ST, largest first.
std::string report_table(const json& report);

}  // namespace ss::campaign
