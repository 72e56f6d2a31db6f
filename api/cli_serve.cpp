// `spreadsense serve`: its command line (CLI11, engine/util/command_line.hpp), the HTTP service
// with its embedded scheduler and calibrations, and the demo campaigns.
#include "api/cli_serve.hpp"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <optional>
#include <thread>

#include "api/api.hpp"
#include "api/calibration_runner.hpp"
#include "api/campaign_runner.hpp"
#include "api/server.hpp"
#include "db/store.hpp"
#include "engine/cli.hpp"
#include "engine/util/command_line.hpp"
#include "orchestrator/cli_util.hpp"
#include "orchestrator/execution/executor_factory.hpp"

#ifndef SS_WEB_STATIC_DIR
#define SS_WEB_STATIC_DIR "web_static"
#endif
#ifndef SS_VERSION
#define SS_VERSION "0.0.0"
#endif

namespace ss {

namespace {

constexpr const char* kUsage =
    "usage: spreadsense serve [--db PATH] [--port 8080] [--bind 127.0.0.1] [--workers N]\n"
    "                         [--token T] [--static DIR] [--demo]\n"
    "                         [--executor local|slurm] [--slurm-... settings]\n"
    "  --db PATH      SQLite store (default spreadsense.db); PATH.work/ holds the runs' files\n"
    "  --port N       TCP port, 0 for any free one (default 8080)\n"
    "  --bind ADDR    address to listen on (default 127.0.0.1); any non-loopback address\n"
    "                 needs --token\n"
    "  --token T      every POST then needs 'Authorization: Bearer T' (at least 16 printable\n"
    "                 characters; the SPREADSENSE_TOKEN environment variable works too)\n"
    "  --static DIR   the dashboard's folder (default: the source tree's web_static/)\n"
    "  --demo         submit the demo campaigns (function OAT, Sobol, Morris and a small\n"
    "                 spreading OAT) unless they are already in the store\n"
    "The first line on stdout is 'spreadsense serve: dashboard at http://ADDR:PORT/'.\n"
    "SIGINT/SIGTERM stop it: running runs go back to the queue and resume at the next start\n"
    "(with --executor slurm they run on and the next start adopts them); a running calibration\n"
    "stops at its current batch and resumes at the next start. Calibrations always run on local\n"
    "workers (as many as --workers, default the cores).\n"
    "Executor settings (the embedded scheduler's):\n";

std::string usage() { return std::string(kUsage) + campaign::executor_usage(); }

std::atomic<bool> g_stop{false};
extern "C" void on_serve_signal(int) { g_stop.store(true); }

// Small campaigns that exercise every view of the dashboard: OAT with replicate noise, Sobol,
// Morris on analytic functions (instant), and a DEM spreading OAT whose factors sit on two
// contact types (a minute or so of CPU per run).
std::vector<json> demo_campaigns() {
  const json fn_limits = {{"max_runs", 2000}, {"run_timeout_s", 60}, {"max_attempts", 2}};
  json oat = {{"name", "demo-ishigami-oat"},
              {"base", {{"preset", "function"}, {"overrides", {{"noise_std", 0.25}}}}},
              {"factors",
               {{{"param", "x1"}, {"levels", {-3, -1.5, 0, 1.5, 3}}},
                {{"param", "x2"}, {"levels", {-3, -1.5, 0, 1.5, 3}}},
                {{"param", "x3"}, {"levels", {-3, -1.5, 0, 1.5, 3}}}}},
              {"design", {{"type", "oat"}}},
              {"replicates", {{"same_initial_state", 3}, {"new_generation", 2}}},
              {"metrics", {"y"}},
              {"limits", fn_limits}};
  const double pi = 3.141592653589793;
  json sobol = {{"name", "demo-ishigami-sobol"},
                {"base", {{"preset", "function"}}},
                {"factors",
                 {{{"param", "x1"}, {"bounds", {-pi, pi}}},
                  {{"param", "x2"}, {"bounds", {-pi, pi}}},
                  {{"param", "x3"}, {"bounds", {-pi, pi}}}}},
                {"design", {{"type", "sobol"}, {"n", 64}, {"seed", 7}}},
                {"metrics", {"y"}},
                {"limits", fn_limits}};
  json morris = {
      {"name", "demo-linear-morris"},
      {"base",
       {{"preset", "function"},
        {"overrides",
         {{"name", "linear"}, {"coefficients", {1.0, 2.0, 4.0}}, {"a", nullptr}, {"b", nullptr}}}}},
      {"factors",
       {{{"param", "x1"}, {"bounds", {0, 1}}},
        {{"param", "x2"}, {"bounds", {0, 1}}},
        {{"param", "x3"}, {"bounds", {0, 1}}}}},
      {"design", {{"type", "morris"}, {"r", 8}, {"levels", 4}, {"seed", 3}}},
      {"metrics", {"y"}},
      {"limits", fn_limits}};
  json spreading = {{"name", "demo-spreading-smoke"},
                    {"base", {{"preset", "spreading-smoke"}}},
                    {"factors",
                     {{{"param", "sliding_friction"}, {"contact", "po/po"}, {"levels", {0.7, 1.0}}},
                      {{"param", "sliding_friction"}, {"contact", "all"}, {"levels", {0.7, 1.0}}}}},
                    {"design", {{"type", "oat"}}},
                    {"replicates", {{"same_initial_state", 2}}},
                    {"metrics", {"H_mean_um", "phi_mean", "RA_attack_deg", "RA_HL_deg"}},
                    {"limits", {{"max_runs", 20}, {"run_timeout_s", 900}, {"max_attempts", 2}}}};
  return {oat, sobol, morris, spreading};
}

struct Options {
  std::string db = "spreadsense.db";
  int port = 8080;
  std::string bind = "127.0.0.1";
  campaign::ExecutorSettings executor;
  std::string token;
  std::string static_dir = SS_WEB_STATIC_DIR;
  bool demo = false;
};

// Submits each demo campaign through the API, as a client would; one that is in the store
// already is left as it is.
void submit_demo_campaigns(api::Api& api, const std::string& token) {
  for (const auto& spec : demo_campaigns()) {
    api::Request req;
    req.method = "POST";
    req.path = req.raw_target = "/api/campaigns";
    req.headers["content-type"] = "application/json";
    if (!token.empty()) req.headers["authorization"] = "Bearer " + token;
    req.body = spec.dump();
    const auto res = api.handle(req);
    const auto body = json::parse(res.body, nullptr, false);
    if (res.status == 201 || res.status == 200) {
      std::cerr << "spreadsense serve: demo campaign " << body.value("id", 0) << " \""
                << spec["name"].get<std::string>() << "\" "
                << (res.status == 201 ? "submitted" : "already in the store") << "\n";
    } else {
      std::cerr << "spreadsense serve: demo campaign \"" << spec["name"].get<std::string>()
                << "\" refused: " << res.body << "\n";
    }
  }
}

bool printable_token(const std::string& t) {
  for (unsigned char c : t)
    if (c <= 0x20 || c >= 0x7f) return false;
  return true;
}

int refuse(const std::string& why) {
  std::cerr << "spreadsense serve: " << why << "\n" << usage();
  return kExitInvalid;
}

// Reads the flags into `o` and checks them; an exit status when serve must stop there (--help,
// or a refusal already explained on stderr).
std::optional<int> read_options(const std::vector<std::string>& args, Options& o) {
  if (const char* env = std::getenv("SPREADSENSE_TOKEN")) o.token = env;
  CommandLine app;
  add_help_flag(app);
  campaign::add_executor_flags(app, o.executor);
  add_value_flag(app, "--db", [&o](const std::string& v) { o.db = v; });
  add_value_flag(app, "--port", [&o](const std::string& v) {
    o.port = static_cast<int>(integer_flag_value("--port", v, 0, 65535));
  });
  add_value_flag(app, "--bind", [&o](const std::string& v) { o.bind = v; });
  add_value_flag(app, "--token", [&o](const std::string& v) { o.token = v; });
  add_value_flag(app, "--static", [&o](const std::string& v) { o.static_dir = v; });
  add_switch(app, "--demo", o.demo);
  const ArgsOutcome parsed = parse_args(app, args);
  switch (parsed.kind) {
    case ArgsOutcome::Kind::help:
      std::cout << usage();
      return kExitOk;
    case ArgsOutcome::Kind::bad_value:
      return refuse(parsed.text);
    case ArgsOutcome::Kind::unexpected:
      if (campaign::is_executor_flag(parsed.text))
        return refuse(InputError(parsed.text, "needs a value").what());
      return refuse("unexpected argument \"" + parsed.text + "\"");
    case ArgsOutcome::Kind::parsed:
      break;
  }
  if (o.db.empty()) return refuse("--db must not be empty");
  try {
    campaign::finish_executor_settings(o.executor, o.db, cli::self_binary());
  } catch (const InputError& e) {
    return refuse(e.what());
  }
  if (!o.token.empty() &&
      (o.token.size() < 16 || o.token.size() > 4096 || !printable_token(o.token)))
    return refuse("the token must be 16 to 4096 printable characters without spaces");
  if (!api::is_loopback(o.bind) && o.token.empty()) {
    std::cerr << "spreadsense serve: refusing to listen on " << o.bind
              << " without a token: a non-loopback address lets other machines submit and "
                 "cancel campaigns. Give --token T (every POST then needs 'Authorization: "
                 "Bearer T'), or bind to 127.0.0.1.\n";
    return kExitInvalid;
  }
  std::error_code ec;
  if (!std::filesystem::is_directory(o.static_dir, ec))
    std::cerr << "spreadsense serve: warning: no dashboard folder at " << o.static_dir
              << " (the API works; give --static DIR)\n";
  return std::nullopt;
}

}  // namespace

int cmd_serve(const std::vector<std::string>& args) {
  Options o;
  if (const auto exit = read_options(args, o)) return *exit;

  try {
    db::Store store(o.db);
    cli::DatabaseLock lock(o.db, "serve or campaign run");
    api::StoreTurn turn;  // campaigns and calibrations take turns on the store
    api::CampaignRunner runner({o.db, cli::self_binary(), o.executor, 2.0, &turn});
    // Calibrations run beside the campaigns (api/calibration_runner.hpp), on local workers.
    api::CalibrationRunner calibrations({o.db, cli::self_binary(), o.executor.workers, 2.0,
                                         [&runner] { return runner.started(); }, &turn});
    api::RunnerControl control{[&runner] { runner.wake(); },
                               [&runner] { return runner.active_campaign(); },
                               [&calibrations] { calibrations.wake(); },
                               [&calibrations] { return calibrations.active_calibration(); }};
    const bool slurm = o.executor.kind == campaign::ExecutorSettings::Kind::slurm;
    const int workers =
        static_cast<int>(slurm                ? o.executor.slurm.max_jobs
                         : o.executor.workers ? o.executor.workers
                                              : std::max(1u, std::thread::hardware_concurrency()));
    api::Api api({o.static_dir, o.token, workers, SS_VERSION}, store, control);
    api::Server server({o.bind, o.port, 1 << 20}, api);
    std::string error;
    if (!server.bind(error)) {
      std::cerr << "spreadsense serve: " << error << "\n";
      return kExitFailure;
    }

    struct sigaction sa {};
    sa.sa_handler = on_serve_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    // The scheduler thread starts before SIGPIPE is blocked, so the workers it forks keep the
    // default disposition; the HTTP threads (started below) inherit the block, so a client that
    // hangs up makes send() fail with EPIPE instead of killing the service.
    runner.start();
    calibrations.start();
    sigset_t pipe_set;
    sigemptyset(&pipe_set);
    sigaddset(&pipe_set, SIGPIPE);
    pthread_sigmask(SIG_BLOCK, &pipe_set, nullptr);

    if (o.demo) submit_demo_campaigns(api, o.token);

    std::thread http([&server] { server.serve(); });
    const std::string host = o.bind.find(':') != std::string::npos ? "[" + o.bind + "]" : o.bind;
    std::cout << "spreadsense serve: dashboard at http://" << host << ":" << server.port() << "/"
              << std::endl;
    std::cerr << "spreadsense serve: API at http://" << host << ":" << server.port()
              << "/api/ (store " << o.db << ", " << workers
              << (slurm ? " Slurm jobs at most, in " + o.executor.slurm.shared_dir : " workers")
              << (o.token.empty() ? "" : ", token required for POST") << "); Ctrl-C stops\n";
    while (!g_stop.load()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    std::cerr << "spreadsense serve: stopping (running runs go back to the queue)\n";
    server.stop();
    http.join();
    calibrations.request_stop();  // both stop their workers at once
    runner.stop();
    calibrations.stop();
    return kExitOk;
  } catch (const std::exception& e) {
    std::cerr << "spreadsense serve: " << e.what() << "\n";
    return kExitFailure;
  }
}

}  // namespace ss
