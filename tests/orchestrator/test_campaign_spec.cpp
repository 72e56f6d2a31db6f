// Campaign files: validation (each refusal names its JSON path), expansion counts per design,
// run identity (SHA-256 of the canonical scene text).

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <functional>
#include <set>

#include "engine/scene.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "engine/util/sha256.hpp"

using namespace ss;
using namespace ss::campaign;

namespace {

json function_oat() {
  return json::parse(R"({
    "name": "f-oat",
    "base": {"preset": "function"},
    "factors": [{"param": "x1", "levels": [-1, 0, 1]}, {"param": "x2", "levels": [1, 2]}],
    "design": {"type": "oat"},
    "replicates": {"same_initial_state": 3, "new_generation": 2}
  })");
}

json function_sampling(const json& design) {
  json j = json::parse(R"({
    "name": "f-sampling",
    "base": {"preset": "function"},
    "factors": [{"param": "x1", "bounds": [-3, 3]}, {"param": "x2", "bounds": [-3, 3]},
                {"param": "x3", "bounds": [-3, 3]}]
  })");
  j["design"] = design;
  return j;
}

json dem_oat() {
  return json::parse(R"({
    "name": "dem-oat",
    "base": {"preset": "pull_off", "overrides": {"seed": 11}},
    "factors": [{"param": "restitution", "contact": "po/po", "levels": [0.3, 0.9]},
                {"param": "sliding_friction", "contact": "all", "levels": [0.2, 1.2]}],
    "design": {"type": "oat"}
  })");
}

// The field path of the InputError load_campaign throws, or "" if it accepts the file.
std::string refusal(const json& j) {
  try {
    load_campaign(j);
  } catch (const InputError& e) {
    return e.field();
  }
  return "";
}

}  // namespace

TEST(Sha256, FipsTestVectors) {
  // FIPS 180-2, appendix B.1 and the empty message.
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  // B.2: a two-block message (padding spills into a second block).
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(CampaignSpec, AcceptsTheExamplesAndNamesFactors) {
  const auto plan = load_campaign(dem_oat());
  ASSERT_EQ(plan.problem.dim(), 2u);
  EXPECT_EQ(plan.problem.factors[0].name, "restitution@po/po");
  EXPECT_EQ(plan.problem.factors[1].name, "sliding_friction@all");
  EXPECT_EQ(load_campaign(function_oat()).problem.factors[0].name, "x1");
  // Overrides are merged onto the preset.
  EXPECT_EQ(plan.spec.base_scene["seed"], 11);
  EXPECT_EQ(plan.spec.base_scene["contact"]["po/po"]["surface_energy"], 0.0005);
}

TEST(CampaignSpec, RefusesBadFilesWithTheFieldPath) {
  struct Case {
    const char* what;
    std::function<json()> make;
    std::string path;
  };
  const std::vector<Case> cases = {
      {"not an object", [] { return json::array(); }, ""},
      {"no name",
       [] {
         auto j = function_oat();
         j.erase("name");
         return j;
       },
       "name"},
      {"empty name",
       [] {
         auto j = function_oat();
         j["name"] = "";
         return j;
       },
       "name"},
      {"unknown key",
       [] {
         auto j = function_oat();
         j["colour"] = 1;
         return j;
       },
       "colour"},
      {"preset and scene",
       [] {
         auto j = function_oat();
         j["base"]["scene"] = preset_scene("function");
         return j;
       },
       "base"},
      {"unknown preset",
       [] {
         auto j = function_oat();
         j["base"]["preset"] = "nope";
         return j;
       },
       "base.preset"},
      {"override out of range",
       [] {
         auto j = dem_oat();
         j["base"]["overrides"]["contact"] = {{"po/po", {{"restitution", 2}}}};
         return j;
       },
       "base.overrides.contact.po/po.restitution"},
      {"unknown override key",
       [] {
         auto j = dem_oat();
         j["base"]["overrides"]["bogus"] = 1;
         return j;
       },
       "base.overrides.bogus"},
      {"bad whole scene",
       [] {
         auto j = function_oat();
         j["base"] = {{"scene", {{"kind", "function"}}}};
         return j;
       },
       "base.scene.name"},
      {"no factors",
       [] {
         auto j = function_oat();
         j["factors"] = json::array();
         return j;
       },
       "factors"},
      {"unknown parameter",
       [] {
         auto j = function_oat();
         j["factors"][0]["param"] = "x9";
         return j;
       },
       "factors[0].param"},
      {"seed as a factor",
       [] {
         auto j = function_oat();
         j["factors"][0]["param"] = "seed";
         return j;
       },
       "factors[0].param"},
      {"contact missing",
       [] {
         auto j = dem_oat();
         j["factors"][0].erase("contact");
         return j;
       },
       "factors[0].contact"},
      {"unknown contact type",
       [] {
         auto j = dem_oat();
         j["factors"][1]["contact"] = "po/xx";
         return j;
       },
       "factors[1].contact"},
      {"contact on a scene field",
       [] {
         auto j = function_oat();
         j["factors"][0]["contact"] = "po/po";
         return j;
       },
       "factors[0].contact"},
      {"contact parameter on a function scene",
       [] {
         auto j = function_oat();
         j["factors"][0] = {{"param", "restitution"}, {"contact", "all"}, {"levels", {0.5}}};
         return j;
       },
       "factors[0].param"},
      {"level out of physical range",
       [] {
         auto j = dem_oat();
         j["factors"][0]["levels"] = {0.3, 1.5};
         return j;
       },
       "factors[0].levels[1]"},
      {"level twice",
       [] {
         auto j = dem_oat();
         j["factors"][0]["levels"] = {0.3, 0.3};
         return j;
       },
       "factors[0].levels[1]"},
      {"level not a number",
       [] {
         auto j = dem_oat();
         j["factors"][0]["levels"] = {0.3, "high"};
         return j;
       },
       "factors[0].levels[1]"},
      {"factor twice",
       [] {
         auto j = dem_oat();
         j["factors"][1] = j["factors"][0];
         return j;
       },
       "factors[1]"},
      {"no levels nor bounds",
       [] {
         auto j = dem_oat();
         j["factors"][0].erase("levels");
         return j;
       },
       "factors[0]"},
      {"oat without levels",
       [] {
         auto j = dem_oat();
         j["factors"][0].erase("levels");
         j["factors"][0]["bounds"] = {0.2, 0.8};
         return j;
       },
       "factors[0].levels"},
      {"oat around differing types",
       [] {
         auto j = dem_oat();
         j["factors"][0] = {{"param", "surface_energy"}, {"contact", "all"}, {"levels", {0.001}}};
         return j;
       },
       "factors[0].param"},
      {"bounds reversed",
       [] {
         auto j = function_sampling({{"type", "lhs"}, {"n", 4}});
         j["factors"][0]["bounds"] = {3, -3};
         return j;
       },
       "factors[0].bounds"},
      {"bound out of physical range",
       [] {
         auto j = dem_oat();
         j["design"] = {{"type", "lhs"}, {"n", 4}};
         j["factors"] = json::array(
             {{{"param", "sliding_friction"}, {"contact", "po/pl"}, {"bounds", {0.2, 11}}}});
         return j;
       },
       "factors[0].bounds[1]"},
      {"sampling without bounds",
       [] {
         auto j = function_oat();
         j["design"] = {{"type", "sobol"}, {"n", 8}};
         j.erase("replicates");
         return j;
       },
       "factors[0].bounds"},
      {"sampling all and one type",
       [] {
         auto j = dem_oat();
         j["design"] = {{"type", "lhs"}, {"n", 4}};
         j["factors"] = json::array(
             {{{"param", "restitution"}, {"contact", "all"}, {"bounds", {0.2, 0.8}}},
              {{"param", "restitution"}, {"contact", "po/pl"}, {"bounds", {0.2, 0.8}}}});
         return j;
       },
       "factors[1]"},
      {"unknown design",
       [] {
         auto j = function_oat();
         j["design"]["type"] = "taguchi";
         return j;
       },
       "design.type"},
      {"oat with a setting",
       [] {
         auto j = function_oat();
         j["design"]["n"] = 3;
         return j;
       },
       "design.n"},
      {"sobol without n",
       [] {
         return function_sampling({{"type", "sobol"}});
       },
       "design.n"},
      {"morris odd levels",
       [] {
         return function_sampling({{"type", "morris"}, {"r", 4}, {"levels", 5}});
       },
       "design.levels"},
      {"over max_runs",
       [] {
         auto j = function_sampling({{"type", "sobol"}, {"n", 1024}});
         j["limits"] = {{"max_runs", 500}};
         return j;
       },
       "design"},
      {"negative replicates",
       [] {
         auto j = function_oat();
         j["replicates"]["new_generation"] = -1;
         return j;
       },
       "replicates.new_generation"},
      {"no same-state run",
       [] {
         auto j = function_oat();
         j["replicates"]["same_initial_state"] = 0;
         return j;
       },
       "replicates.same_initial_state"},
      {"replicates of a sampling design",
       [] {
         auto j = function_sampling({{"type", "lhs"}, {"n", 4}});
         j["replicates"] = {{"new_generation", 2}};
         return j;
       },
       "replicates.every_point"},
      {"empty metric",
       [] {
         auto j = function_oat();
         j["metrics"] = {"y", ""};
         return j;
       },
       "metrics[1]"},
      {"metrics not a list",
       [] {
         auto j = function_oat();
         j["metrics"] = "y";
         return j;
       },
       "metrics"},
      {"zero timeout",
       [] {
         auto j = function_oat();
         j["limits"] = {{"run_timeout_s", 0}};
         return j;
       },
       "limits.run_timeout_s"},
      {"unknown limit",
       [] {
         auto j = function_oat();
         j["limits"] = {{"max_rusn", 3}};
         return j;
       },
       "limits.max_rusn"},
  };
  for (const auto& c : cases) EXPECT_EQ(refusal(c.make()), c.path) << c.what;
  EXPECT_EQ(refusal(function_oat()), "");
  EXPECT_EQ(refusal(dem_oat()), "");
}

TEST(CampaignSpec, ErrorMessagesGiveTheReason) {
  auto j = dem_oat();
  j["factors"][0]["levels"] = {0.3, 1.5};
  try {
    load_campaign(j);
    FAIL() << "accepted a restitution of 1.5";
  } catch (const InputError& e) {
    // parse_scene's range, reported against the campaign file's field.
    EXPECT_NE(std::string(e.what()).find("[0, 1]"), std::string::npos) << e.what();
  }
}

TEST(CampaignPlan, OatCountsKindsAndSeeds) {
  const auto plan = load_campaign(function_oat());
  // Reference + x1 at -1 and 1 (0 is the reference) + x2 at 1 and 2; then 2 same-state and 2
  // new-generation replicates of the reference.
  ASSERT_EQ(plan.points.size(), 5u);
  ASSERT_EQ(plan.runs.size(), 9u);
  const json base = preset_scene("function");
  EXPECT_EQ(plan.runs[0].hash, scene_hash(base)) << "the reference run is the base scene itself";
  std::set<std::string> hashes;
  for (const auto& r : plan.runs) hashes.insert(r.hash);
  EXPECT_EQ(hashes.size(), 9u);
  int same = 0, gen = 0;
  for (const auto& r : plan.runs) {
    if (r.replicate_kind == kSameState) {
      ++same;
      EXPECT_EQ(r.point_index, 0);
      EXPECT_EQ(r.scene["seed"], base["seed"]);
      EXPECT_EQ(r.scene["replicate"], r.replicate_index);
    } else if (r.replicate_kind == kNewGeneration) {
      ++gen;
      EXPECT_EQ(r.point_index, 0);
      EXPECT_EQ(r.seed, base["seed"].get<std::uint64_t>() +
                            1000 * static_cast<std::uint64_t>(r.replicate_index));
    }
  }
  EXPECT_EQ(same, 2);
  EXPECT_EQ(gen, 2);
  // Runs are by point, then replicate: the reference's replicates come before point 1, which
  // moves x1 only.
  const auto& row1 = plan.runs[5];
  ASSERT_EQ(row1.point_index, 1);
  EXPECT_EQ(row1.scene["x1"], -1.0);
  EXPECT_EQ(row1.scene["x2"], base["x2"]);
  EXPECT_EQ(row1.factors["x2"], 0.0);
}

TEST(CampaignPlan, ContactAllSetsTheThreeTypes) {
  const auto plan = load_campaign(dem_oat());
  for (const auto& r : plan.runs) {
    if (r.factors["sliding_friction@all"] != 1.2) continue;
    for (const char* t : kContactTypes) EXPECT_EQ(r.scene["contact"][t]["sliding_friction"], 1.2);
    return;
  }
  FAIL() << "no run at sliding_friction@all = 1.2";
}

TEST(CampaignPlan, CountsPerDesign) {
  auto ff = function_oat();
  ff["design"] = {{"type", "full_factorial"}};
  ff.erase("replicates");
  EXPECT_EQ(load_campaign(ff).runs.size(), 6u);  // 3 x 2 levels
  EXPECT_EQ(load_campaign(function_sampling({{"type", "lhs"}, {"n", 10}})).runs.size(), 10u);
  EXPECT_EQ(load_campaign(function_sampling({{"type", "sobol"}, {"n", 8}})).runs.size(),
            40u);  // N (D + 2)
  EXPECT_EQ(load_campaign(function_sampling({{"type", "morris"}, {"r", 4}})).points.size(),
            16u);  // r (D + 1)
  auto every = function_sampling({{"type", "sobol"}, {"n", 4}});
  every["replicates"] = {{"same_initial_state", 2}, {"new_generation", 1}, {"every_point", true}};
  EXPECT_EQ(load_campaign(every).runs.size(), 60u);  // 20 points x 3 runs
}

TEST(CampaignPlan, RunHashIsSha256OfTheCanonicalScene) {
  // The canonical text, written by hand: sorted keys, no spaces, shortest round-trip numbers.
  const json scene = json::parse(
      R"({"x3": 0.5, "x2": 0.0, "x1": -1.25, "seed": 3, "replicate": 0, "noise_std": 0.0,
          "name": "ishigami", "kind": "function", "b": 0.1, "a": 7.0})");
  const std::string text =
      R"({"a":7.0,"b":0.1,"kind":"function","name":"ishigami","noise_std":0.0,"replicate":0,)"
      R"("seed":3,"x1":-1.25,"x2":0.0,"x3":0.5})";
  EXPECT_EQ(scene.dump(), text);
  EXPECT_EQ(scene_hash(scene), sha256_hex(text));
  // Same spec, same hashes; the seed is part of the identity.
  const auto a = load_campaign(function_oat()), b = load_campaign(function_oat());
  for (std::size_t i = 0; i < a.runs.size(); ++i) EXPECT_EQ(a.runs[i].hash, b.runs[i].hash);
  json reseeded = scene;
  reseeded["seed"] = 4;
  EXPECT_NE(scene_hash(reseeded), scene_hash(scene));
}

TEST(CampaignPlan, IntegerFieldsStayIntegers) {
  // A factor on an integer field must not turn 3 into 3.0, a different text and hash.
  const json base = preset_scene("function");
  FactorSpec f;
  f.param = "seed";  // an integer field (refused as a factor by the spec, fine for apply)
  EXPECT_TRUE(apply_factor(base, f, 5.0)["seed"].is_number_integer());
  f.param = "x1";
  EXPECT_TRUE(apply_factor(base, f, 5.0)["x1"].is_number_float());
}

TEST(CampaignPlan, ExperimentFilesAreValid) {
  for (const char* name : {"ishigami-sobol", "reference-oat-smoke", "reference-oat-quick", "reference-oat-standard"}) {
    const std::string path =
        std::string(SS_SOURCE_DIR) + "/experiments/campaigns/" + name + ".json";
    std::ifstream f(path);
    ASSERT_TRUE(f) << path;
    const json j = json::parse(f);
    const std::string preset = j["base"]["preset"];
    const auto names = preset_names();
    if (std::find(names.begin(), names.end(), preset) == names.end()) {
      std::cerr << "[ skipped  ] " << name << ": preset " << preset << " not in this build yet\n";
      continue;
    }
    EXPECT_NO_THROW(load_campaign(j)) << name;
  }
}
