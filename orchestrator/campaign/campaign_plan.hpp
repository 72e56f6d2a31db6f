#pragma once
// Expansion of a campaign spec into runs: design points, then replicates, each a fully resolved
// scene identified by the SHA-256 of its canonical JSON text (seed included), so the same run is
// recognised in any campaign and computed once.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "db/store.hpp"
#include "orchestrator/campaign/campaign_spec.hpp"
#include "orchestrator/designs/morris_sampler.hpp"
#include "orchestrator/designs/oat_sampler.hpp"
#include "orchestrator/designs/sobol_sampler.hpp"
#include "orchestrator/designs/problem.hpp"

namespace ss::campaign {

// replicate_kind values of the store's campaign_runs.
inline constexpr const char* kPointRun = "none";
inline constexpr const char* kSameState = "same_state";
inline constexpr const char* kNewGeneration = "new_generation";
// A new generation k takes the base seed + k * this, far from seeds users pick by hand.
inline constexpr std::uint64_t kGenerationSeedStep = 1000;

struct PlannedRun {
  std::int64_t point_index = 0;
  std::string replicate_kind = kPointRun;
  std::int64_t replicate_index = 0;  // 0 for the point's own run
  json factors = json::object();     // {factor name: value} at this point
  json scene;                        // fully resolved
  std::string hash;                  // scene_hash(scene)
  std::uint64_t seed = 0;            // scene's seed (0 if it has none)
};

struct CampaignPlan {
  CampaignSpec spec;
  doe::Problem problem;  // factor names (FactorSpec::name), bounds, levels, references
  doe::Points points;    // one row per design point, in factor order
  // What the analysers need besides the points, for the designs that have it.
  std::optional<doe::OatDesign> oat;
  std::optional<doe::MorrisDesign> morris;
  std::optional<doe::SaltelliLayout> sobol;
  std::vector<PlannedRun> runs;  // by point, then replicate

  std::vector<db::PointRun> point_runs() const;  // what Store::create_campaign takes
};

// Lowercase hex SHA-256 of scene.dump(): nlohmann's dump sorts keys and prints numbers in their
// shortest round-trip form, so equal scenes give equal text.
std::string scene_hash(const json& scene);

// Expands the design and the replicates and checks every resolved scene with parse_scene.
// Throws InputError: "design" for a design over limits.max_runs or one the sampler refuses,
// "replicates.*" for replicate scenes the engine refuses.
CampaignPlan plan_campaign(const CampaignSpec& spec);

// parse_campaign_spec then plan_campaign.
CampaignPlan load_campaign(const json& campaign_file);

// The campaign this spec already started (same name, same spec hash) that is not cancelled,
// if any: submitting the same file twice continues it instead of starting a second one.
std::optional<std::int64_t> find_live_campaign(db::Store& store, const CampaignSpec& spec);

}  // namespace ss::campaign
