// `spreadsense campaign run|status|report|cancel`: the command line (CLI11 subcommands,
// engine/util/command_line.hpp), the run with its progress bar, and the stored campaigns' views.
#include "orchestrator/campaign/cli_campaign.hpp"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <climits>
#include <cstdio>
#include <iostream>
#include <optional>

#include "engine/cli.hpp"
#include "engine/util/command_line.hpp"
#include "engine/util/file_io.hpp"
#include "engine/util/parse_int.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/campaign/report.hpp"
#include "orchestrator/cli_util.hpp"
#include "orchestrator/execution/executor_factory.hpp"
#include "orchestrator/execution/scheduler.hpp"

namespace ss {

namespace {

constexpr const char* kUsageHead =
    "usage: spreadsense campaign run FILE --db PATH [--workers N] [--executor local|slurm]\n"
    "                                [--slurm-... settings] [--json]\n"
    "       spreadsense campaign status --db PATH [ID] [--json]\n"
    "       spreadsense campaign report --db PATH ID [--json]\n"
    "       spreadsense campaign cancel --db PATH ID\n"
    "campaign run's executor:\n";

std::string usage() { return std::string(kUsageHead) + campaign::executor_usage(); }

constexpr const char* kSubcommands[] = {"run", "status", "report", "cancel"};

std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) { g_stop.store(true); }

struct Args {
  std::string sub, file, db;
  std::optional<std::int64_t> id;
  campaign::ExecutorSettings executor;
  bool json_out = false;
};

void progress_bar(const campaign::CampaignState& s) {
  const auto& p = s.progress;
  const std::int64_t ended = p.total - p.queued - p.running;
  const int width = 30;
  const int filled = p.total > 0 ? static_cast<int>(width * ended / p.total) : 0;
  std::string eta = s.eta_s < 0 ? "?" : std::to_string(static_cast<long long>(s.eta_s)) + " s";
  std::fprintf(
      stderr, "\r[%.*s%*s] %lld/%lld ended: %lld done, %lld running, %lld failed  ETA %s   ",
      filled, "##############################", width - filled, "", static_cast<long long>(ended),
      static_cast<long long>(p.total), static_cast<long long>(p.done),
      static_cast<long long>(p.running), static_cast<long long>(p.failed), eta.c_str());
  std::fflush(stderr);
}

void print_state(const campaign::CampaignState& s, bool as_json) {
  if (as_json) {
    std::cout << s.to_json().dump() << "\n";
    return;
  }
  const auto& p = s.progress;
  std::cout << "campaign " << s.id << " \"" << s.name << "\": " << db::to_string(s.status) << ", "
            << p.total << " runs: " << p.done << " done, " << p.running << " running, " << p.queued
            << " queued, " << p.failed << " failed, " << p.unstable << " unstable, " << p.cancelled
            << " cancelled";
  if (s.eta_s > 0) std::cout << ", ETA " << static_cast<long long>(s.eta_s) << " s";
  std::cout << "\n";
}


int exit_code_for(db::CampaignStatus status) {
  switch (status) {
    case db::CampaignStatus::done:
      return kExitOk;
    case db::CampaignStatus::failed:
      return kExitFailure;
    default:
      return kExitCancelled;  // cancelled, or stopped by a signal (resumable)
  }
}

int run_campaign(const Args& a) {
  campaign::CampaignPlan plan;
  try {
    const std::string text = read_text_file(a.file, "FILE");
    const auto j = json::parse(text, nullptr, false);
    if (j.is_discarded()) throw InputError("", "not valid JSON");
    plan = campaign::load_campaign(j);
  } catch (const InputError& e) {
    // Refused before the database is opened: nothing is stored.
    std::cerr << "spreadsense campaign run: " << a.file << ": " << e.what() << "\n";
    return kExitInvalid;
  }
  db::Store store(a.db);
  cli::DatabaseLock lock(a.db, "campaign run or calibrate", "; wait for it or cancel its campaign");
  std::int64_t id = 0;
  if (const auto existing = campaign::find_live_campaign(store, plan.spec)) {
    id = *existing;
    if (!a.json_out) std::cerr << "resuming campaign " << id << "\n";
  } else {
    id = store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
    store.add_event("campaign_created", std::to_string(plan.runs.size()) + " runs", id);
    if (!a.json_out)
      std::cerr << "created campaign " << id << " (" << plan.runs.size() << " runs)\n";
  }
  const auto campaign = store.get_campaign(id);
  db::CampaignStatus status = campaign->status;
  if (status != db::CampaignStatus::done && status != db::CampaignStatus::failed) {
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);

    const auto executor = campaign::make_executor(a.executor, a.db, cli::self_binary());
    campaign::SchedulerOptions options;
    options.max_attempts = plan.spec.limits.max_attempts;
    options.run_timeout_s = plan.spec.limits.run_timeout_s;
    options.checkpoints = plan.spec.limits.checkpoints;
    options.stop = &g_stop;
    const bool tty = !a.json_out && ::isatty(STDERR_FILENO);
    if (tty) options.on_progress = progress_bar;
    campaign::Scheduler scheduler(store, *executor, options);
    status = scheduler.run(id);
    if (tty) std::fprintf(stderr, "\n");
  }
  print_state(campaign::campaign_state(store, id), a.json_out);
  return exit_code_for(status);
}

int status_campaigns(const Args& a) {
  db::Store store(a.db);
  if (a.id) {
    print_state(campaign::campaign_state(store, *a.id), a.json_out);
    return kExitOk;
  }
  json all = json::array();
  for (const auto& c : store.list_campaigns()) {
    const auto s = campaign::campaign_state(store, c.id);
    if (a.json_out) {
      all.push_back(s.to_json());
    } else {
      print_state(s, false);
    }
  }
  if (a.json_out) std::cout << all.dump() << "\n";
  return kExitOk;
}

int report_campaign(const Args& a) {
  db::Store store(a.db);
  const json report = campaign::campaign_report(store, *a.id);
  if (a.json_out) {
    std::cout << report.dump(2) << "\n";
  } else {
    std::cout << campaign::report_table(report);
  }
  return kExitOk;
}

int cancel_campaign(const Args& a) {
  db::Store store(a.db);
  if (!store.get_campaign(*a.id))
    throw InputError("ID", "no campaign with id " + std::to_string(*a.id));
  const auto n = store.cancel_campaign(*a.id);
  store.add_event("campaign_cancelled", std::to_string(n) + " queued runs cancelled", *a.id);
  std::cout << "campaign " << *a.id << " cancelled: " << n
            << " queued runs cancelled; an orchestrator running it stops its workers\n";
  return kExitOk;
}

// The command line: `run` takes FILE and the executor flags, the others an ID; the first
// argument names the subcommand (or asks for help).
void declare_flags(CommandLine& app, Args& a, std::string& id_text) {
  add_help_flag(app);
  app.require_subcommand();
  for (const char* name : kSubcommands) {
    CommandLine& sub = app.add_subcommand(name);
    add_value_flag(sub, "--db", [&a](const std::string& v) { a.db = v; });
    add_switch(sub, "--json", a.json_out);
    if (sub.name() == "run") {
      add_positional(sub, "FILE", a.file);
      campaign::add_executor_flags(sub, a.executor);
    } else {
      add_positional(sub, "ID", id_text);
    }
  }
}

}  // namespace

int cmd_campaign(const std::vector<std::string>& args) {
  Args a;
  if (args.empty()) {
    std::cerr << usage();
    return kExitInvalid;
  }
  a.sub = args[0];
  auto bad = [](const std::string& why) {
    std::cerr << "spreadsense campaign: " << why << "\n" << usage();
    return kExitInvalid;
  };
  const bool help = a.sub == "--help" || a.sub == "-h";
  if (!help &&
      std::find(std::begin(kSubcommands), std::end(kSubcommands), a.sub) == std::end(kSubcommands))
    return bad("unknown subcommand \"" + a.sub + "\"");
  CommandLine app;
  std::string id_text;
  declare_flags(app, a, id_text);
  const ArgsOutcome parsed = parse_args(app, args);
  switch (parsed.kind) {
    case ArgsOutcome::Kind::help:
      std::cout << usage();
      return kExitOk;
    case ArgsOutcome::Kind::bad_value:
      return bad(parsed.text);
    case ArgsOutcome::Kind::unexpected:
      if (a.sub == "run" && campaign::is_executor_flag(parsed.text))
        return bad(InputError(parsed.text, "needs a value").what());
      return bad("unexpected argument \"" + parsed.text + "\"");
    case ArgsOutcome::Kind::parsed:
      break;
  }
  if (!id_text.empty()) {
    const auto n = parse_int(id_text, 1, LLONG_MAX);
    if (!n) return bad("campaign ID must be a positive integer, got \"" + id_text + "\"");
    a.id = *n;
  }
  if (a.db.empty()) return bad("--db PATH is required");
  if (a.sub == "run" && a.file.empty()) return bad("run needs a campaign FILE");
  if (a.sub == "run") {
    try {
      // Before the database is opened: bad settings store nothing.
      campaign::finish_executor_settings(a.executor, a.db, cli::self_binary());
    } catch (const InputError& e) {
      return bad(e.what());
    }
  }
  if ((a.sub == "report" || a.sub == "cancel") && !a.id) return bad(a.sub + " needs a campaign ID");
  if (a.sub != "run" && !cli::file_exists(a.db)) {
    std::cerr << "spreadsense campaign " << a.sub << ": no database at " << a.db << "\n";
    return kExitInvalid;
  }
  try {
    if (a.sub == "run") return run_campaign(a);
    if (a.sub == "status") return status_campaigns(a);
    if (a.sub == "report") return report_campaign(a);
    return cancel_campaign(a);
  } catch (const InputError& e) {
    std::cerr << "spreadsense campaign " << a.sub << ": " << e.what() << "\n";
    return kExitInvalid;
  } catch (const std::exception& e) {
    std::cerr << "spreadsense campaign " << a.sub << ": " << e.what() << "\n";
    return kExitFailure;
  }
}

}  // namespace ss
