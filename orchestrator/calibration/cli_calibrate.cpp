// `spreadsense calibrate FILE` and `calibrate show [ID]`: the command line (CLI11,
// engine/util/command_line.hpp), the run, and the stored calibrations' reports.
#include "orchestrator/calibration/cli_calibrate.hpp"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <climits>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>

#include "engine/cli.hpp"
#include "engine/util/command_line.hpp"
#include "engine/util/file_io.hpp"
#include "engine/util/parse_int.hpp"
#include "orchestrator/calibration/service.hpp"
#include "orchestrator/cli_util.hpp"

namespace ss {

namespace {

constexpr const char* kUsage =
    "usage: spreadsense calibrate FILE --db PATH [--workers N] [--json]\n"
    "       spreadsense calibrate show --db PATH [ID] [--json]\n";

std::atomic<bool> g_stop{false};
extern "C" void on_calibrate_signal(int) { g_stop.store(true); }

std::string num(const json& v, int precision = 6) {
  if (!v.is_number()) return "-";
  std::ostringstream o;
  o << std::setprecision(precision) << v.get<double>();
  return o.str();
}

// The readable report of a stored calibration.
void print_report(const json& c) {
  std::cout << "calibration " << c["id"] << " \"" << c["name"].get<std::string>()
            << "\": " << c["status"].get<std::string>();
  if (!c["reason"].get<std::string>().empty())
    std::cout << " (" << c["reason"].get<std::string>() << ")";
  std::cout << "\n";
  const json& r = c["result"];
  if (r.is_null()) {
    std::cout << c["evaluations"] << " evaluations so far, best misfit " << num(c["best_misfit"])
              << "\n";
    return;
  }
  std::map<std::string, int> phases;
  for (const auto& e : r["history"]) ++phases[e["phase"].get<std::string>()];
  std::cout << r["evaluations"] << " evaluations (";
  bool first = true;
  for (const auto& [p, n] : phases)
    std::cout << (first ? "" : ", ") << p << " " << n, first = false;
  std::cout << "), misfit " << num(r["misfit"]) << ", chi2 with replicate noise " << num(r["chi2"])
            << ", dof " << r["dof"] << "\n\n";
  std::cout << std::left << std::setw(28) << "parameter" << std::setw(14) << "best" << std::setw(14)
            << "std" << std::setw(14) << "identifiable"
            << "null share\n";
  for (auto it = r["best"].begin(); it != r["best"].end(); ++it) {
    const bool ok = r["identifiable"][it.key()].get<bool>();
    std::cout << std::setw(28) << it.key() << std::setw(14) << num(*it) << std::setw(14)
              << num(r["uncertainty"][it.key()]) << std::setw(14) << (ok ? "yes" : "NO")
              << num(r["identifiability"]["null_share"][it.key()], 3) << "\n";
  }
  std::cout << "\n"
            << std::setw(24) << "target" << std::setw(14) << "value" << std::setw(14) << "fitted"
            << std::setw(14) << "residual" << std::setw(14) << "sigma_eff"
            << "replicate std\n";
  for (auto it = r["targets"].begin(); it != r["targets"].end(); ++it) {
    std::cout << std::setw(24) << it.key() << std::setw(14) << num((*it)["value"]) << std::setw(14)
              << num(r["outputs"][it.key()]) << std::setw(14) << num(r["residuals"][it.key()])
              << std::setw(14) << num((*it)["effective_sigma"]) << num((*it)["replicate_std"])
              << "\n";
  }
  const auto& names = r["correlation"]["factors"];
  if (names.size() > 1) {
    std::cout << "\ncorrelation\n";
    for (std::size_t i = 0; i < names.size(); ++i) {
      std::cout << std::setw(28) << names[i].get<std::string>();
      for (const auto& v : r["correlation"]["matrix"][i]) std::cout << std::setw(10) << num(v, 3);
      std::cout << "\n";
    }
  }
  const auto& id = r["identifiability"];
  std::cout << "\nsingular values of the weighted Jacobian:";
  for (const auto& s : id["singular_values"]) std::cout << " " << num(s, 4);
  std::cout << "\nundetermined below " << num(id["cutoff"], 4) << " (" << num(id["threshold"])
            << " x the largest, or the finite-difference noise); a parameter with more than "
            << num(id["null_share_limit"]) << " of its direction there is not identifiable\n";
  std::cout << "stop: " << r["stop_reason"].get<std::string>() << "\n";
  for (const auto& n : r["notes"]) std::cout << "note: " << n.get<std::string>() << "\n";
}

int run_file(const std::string& file, const std::string& db_path, std::size_t workers,
             bool json_out) {
  calibration::CalibrationSpec spec;
  try {
    const std::string text = read_text_file(file, "FILE");
    const auto j = json::parse(text, nullptr, false);
    if (j.is_discarded()) throw InputError("", "not valid JSON");
    spec = calibration::parse_calibration_spec(j);
  } catch (const InputError& e) {
    // Refused before the database is opened: nothing is stored.
    std::cerr << "spreadsense calibrate: " << file << ": " << e.what() << "\n";
    return kExitInvalid;
  }
  db::Store store(db_path);
  cli::DatabaseLock lock(db_path, "campaign run or calibrate",
                         "; wait for it or cancel its campaign");
  calibration::Submitted sub;
  try {
    sub = calibration::submit_calibration(store, spec);
  } catch (const InputError& e) {
    std::cerr << "spreadsense calibrate: " << file << ": " << e.what() << "\n";
    return kExitInvalid;
  }
  if (!json_out)
    std::cerr << (sub.resumed ? "resuming" : "created") << " calibration " << sub.id << "\n";
  struct sigaction sa {};
  sa.sa_handler = on_calibrate_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  calibration::ExecutionOptions options;
  options.worker_binary = cli::self_binary();
  options.work_dir = db_path + ".work";
  options.workers = workers;
  options.stop = &g_stop;
  const bool tty = !json_out && ::isatty(STDERR_FILENO);
  if (tty) {
    options.on_progress = [&](const campaign::CampaignState&) {
      std::fprintf(stderr, "\r%zu evaluations   ", store.calibration_evaluations(sub.id).size());
      std::fflush(stderr);
    };
  }
  const auto status = calibration::run_calibration(store, sub.id, spec, options);
  if (tty) std::fprintf(stderr, "\n");
  const json c = calibration::calibration_json(store, sub.id);
  if (json_out) {
    json out = c["result"].is_null() ? json{{"id", sub.id}} : c["result"];
    out["status"] = c["status"];
    out["id"] = sub.id;
    if (!c["reason"].get<std::string>().empty() && status != db::CalibrationStatus::done)
      out["reason"] = c["reason"];
    std::cout << out.dump(2) << "\n";
  } else {
    print_report(c);
  }
  switch (status) {
    case db::CalibrationStatus::done:
      return kExitOk;
    case db::CalibrationStatus::failed:
      return kExitFailure;
    default:
      return kExitCancelled;
  }
}

int show(const std::string& db_path, std::optional<std::int64_t> id, bool json_out) {
  db::Store store(db_path);
  if (!id) {
    const json all = calibration::list_calibrations_json(store);
    if (json_out) {
      std::cout << all.dump(2) << "\n";
    } else {
      for (const auto& c : all)
        std::cout << "calibration " << c["id"] << " \"" << c["name"].get<std::string>()
                  << "\": " << c["status"].get<std::string>() << ", " << c["evaluations"]
                  << " evaluations, best misfit " << num(c["best_misfit"]) << "\n";
    }
    return kExitOk;
  }
  const json c = calibration::calibration_json(store, *id, json_out);
  if (json_out) {
    std::cout << c.dump(2) << "\n";
  } else {
    print_report(c);
  }
  return kExitOk;
}

}  // namespace

int cmd_calibrate(const std::vector<std::string>& args) {
  auto bad = [](const std::string& why) {
    std::cerr << "spreadsense calibrate: " << why << "\n" << kUsage;
    return kExitInvalid;
  };
  if (args.empty()) return bad("needs a calibration FILE or `show`");
  if (args[0] == "--help" || args[0] == "-h") {
    std::cout << kUsage;
    return kExitOk;
  }
  // `show` only as the first argument (elsewhere it is a FILE's name): the two command lines
  // are two apps, not CLI11 subcommands, which would be recognised anywhere.
  const bool showing = args[0] == "show";
  std::string file, db_path, id_text;
  std::size_t workers = 0;
  bool json_out = false;
  CommandLine app;
  add_value_flag(app, "--db", [&db_path](const std::string& v) { db_path = v; });
  add_switch(app, "--json", json_out);
  if (showing) {
    add_positional(app, "ID", id_text);
  } else {
    add_positional(app, "FILE", file);
    add_value_flag(app, "--workers", [&workers](const std::string& v) {
      workers = static_cast<std::size_t>(integer_flag_value("--workers", v, 1, 1024));
    });
  }
  const ArgsOutcome parsed =
      parse_args(app, showing ? std::vector<std::string>(args.begin() + 1, args.end()) : args);
  if (parsed.kind == ArgsOutcome::Kind::bad_value) return bad(parsed.text);
  if (parsed.kind != ArgsOutcome::Kind::parsed)
    return bad("unexpected argument \"" + parsed.text + "\"");
  std::optional<std::int64_t> id;
  if (!id_text.empty()) {
    const auto n = parse_int(id_text, 1, LLONG_MAX);
    if (!n) return bad("calibration ID must be a positive integer, got \"" + id_text + "\"");
    id = *n;
  }
  if (db_path.empty()) return bad("--db PATH is required");
  if (!showing && file.empty()) return bad("needs a calibration FILE");
  if (showing && !cli::file_exists(db_path)) {
    std::cerr << "spreadsense calibrate show: no database at " << db_path << "\n";
    return kExitInvalid;
  }
  try {
    return showing ? show(db_path, id, json_out) : run_file(file, db_path, workers, json_out);
  } catch (const InputError& e) {
    std::cerr << "spreadsense calibrate: " << e.what() << "\n";
    return kExitInvalid;
  } catch (const std::exception& e) {
    std::cerr << "spreadsense calibrate: " << e.what() << "\n";
    return kExitFailure;
  }
}

}  // namespace ss
