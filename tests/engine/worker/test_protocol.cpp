// engine/worker/protocol: the job folder layout, the event lines both sides exchange, the exit
// statuses and the result file, as the protocol's header documents them.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "engine/worker/protocol.hpp"

using namespace ss;
using namespace ss::worker;

TEST(WorkerLayout, JobFolderIsRootHashAttemptN) {
  EXPECT_EQ(job_dir("/w", "ab12"), "/w/ab12");
  EXPECT_EQ(job_file("/w", "ab12"), "/w/ab12/job.json");
  EXPECT_EQ(attempt_dir("/w", "ab12", 3), "/w/ab12/attempt-3");
  EXPECT_EQ(attempt_file(attempt_dir("/w", "ab12", 3), kResultFile),
            "/w/ab12/attempt-3/result.json");
  // Shell variables pass through, as the Slurm task script uses them.
  EXPECT_EQ(attempt_dir("$root", "$hash", "$attempt"), "$root/$hash/attempt-$attempt");
}

TEST(WorkerLayout, OnlyHexHashesAndPositiveAttemptsNameFolders) {
  EXPECT_TRUE(is_valid_hash("0123abcd"));
  for (const char* bad : {"", "../etc", "AB", "a/b", "a b"})
    EXPECT_FALSE(is_valid_hash(bad)) << bad;
  EXPECT_FALSE(is_valid_hash(std::string(kMaxHashLength + 1, 'a')));
  EXPECT_TRUE(is_valid_attempt(1));
  EXPECT_TRUE(is_valid_attempt(kMaxAttempt));
  EXPECT_FALSE(is_valid_attempt(0));
  EXPECT_FALSE(is_valid_attempt(-1));
}

TEST(WorkerCommand, ArgumentVectorWithoutAShell) {
  const std::vector<std::string> expected = {
      "/bin/ss", "worker", "--job", "/w/h/job.json", "--out", "/w/h/attempt-1", "--threads", "4"};
  EXPECT_EQ(worker_command("/bin/ss", "/w/h/job.json", "/w/h/attempt-1", 4), expected);
}

TEST(WorkerCommand, CheckpointFolderIsTheRunsAndIntervalsOfZeroAreLeftToTheWorker) {
  EXPECT_EQ(checkpoint_dir("/w", "ab12"), "/w/ab12/checkpoints");
  std::vector<std::string> expected = {"/bin/ss", "worker", "--job", "/w/h/job.json", "--out",
                                       "/w/h/attempt-2", "--threads", "1", "--checkpoint",
                                       "/w/h/checkpoints"};
  EXPECT_EQ(worker_command("/bin/ss", "/w/h/job.json", "/w/h/attempt-2", 1,
                           {"/w/h/checkpoints", "0", "0"}),
            expected);
  expected.insert(expected.end(), {"--checkpoint-every-s", "60"});
  EXPECT_EQ(worker_command("/bin/ss", "/w/h/job.json", "/w/h/attempt-2", 1,
                           {"/w/h/checkpoints", "60", "0"}),
            expected);
  expected.insert(expected.end(), {"--checkpoint-every-steps", "$steps"});
  EXPECT_EQ(worker_command("/bin/ss", "/w/h/job.json", "/w/h/attempt-2", 1,
                           {"/w/h/checkpoints", "60", "$steps"}),
            expected);
}

TEST(WorkerEvents, LinesAreTheDocumentedJsonObjects) {
  EXPECT_EQ(to_line(Event::start(42)), R"({"event":"start","pid":42})");
  EXPECT_EQ(to_line(Event::resumed(12000)), R"({"event":"resumed","step":12000})");
  EXPECT_EQ(to_line(Event::done(RunOutcome::Unstable, "overlap")),
            R"({"event":"done","reason":"overlap","status":"unstable"})");
  EXPECT_EQ(to_line(Event::error("contact.po/po", "must be in [0, 1]")),
            R"({"event":"error","field":"contact.po/po","message":"must be in [0, 1]"})");
  EXPECT_EQ(to_line(Event::progress("spread", 0.5, 0.25, 1000.0, 12.0)),
            R"({"eta_s":12.0,"event":"progress","fraction":0.25,"particle_steps_per_s":1000.0,)"
            R"("phase":"spread","sim_time_s":0.5})");
}

TEST(WorkerEvents, ParsingReadsBackWhatWasWritten) {
  const auto p = parse_event_line(to_line(Event::progress("settle", 0.1, 0.75, 5.0, 3.5)));
  ASSERT_TRUE(p);
  EXPECT_EQ(p->kind, Event::Kind::progress);
  EXPECT_EQ(p->phase, "settle");
  EXPECT_EQ(p->fraction, 0.75);
  EXPECT_EQ(p->eta_s, 3.5);
  const auto e = parse_event_line(to_line(Event::error("job", "cannot open")));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->kind, Event::Kind::error);
  EXPECT_EQ(e->message, "cannot open");
  const auto d = parse_event_line(to_line(Event::done(RunOutcome::Cancelled, "SIGTERM")));
  ASSERT_TRUE(d);
  EXPECT_EQ(d->status, "cancelled");
  const auto r = parse_event_line(R"({"event":"resumed","step":63000})");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->kind, Event::Kind::resumed);
  EXPECT_EQ(r->step, 63000);
}

TEST(WorkerEvents, OtherLinesAreNotEvents) {
  for (const char* line : {"", "progress 50%", "[1, 2]", R"({"event":"bogus"})", R"({"phase":"x"})",
                           R"({"event":"progress","fraction":"half"})", R"({"event":5})"})
    EXPECT_FALSE(parse_event_line(line)) << line;
  // Missing fields take their defaults.
  const auto p = parse_event_line(R"({"event":"progress"})");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->fraction, 0.0);
  EXPECT_EQ(p->eta_s, -1.0);
}

TEST(WorkerExit, StatusesFollowTheOutcome) {
  EXPECT_EQ(exit_code_for(RunOutcome::Ok), 0);
  EXPECT_EQ(exit_code_for(RunOutcome::Failed), 1);
  EXPECT_EQ(exit_code_for(RunOutcome::Unstable), 3);
  EXPECT_EQ(exit_code_for(RunOutcome::Cancelled), 4);
  EXPECT_EQ(kExitInvalid, 2);
  EXPECT_TRUE(exit_code_has_result(kExitOk));
  EXPECT_TRUE(exit_code_has_result(kExitUnstable));
  for (int code : {1, 2, 4, 127, -1}) EXPECT_FALSE(exit_code_has_result(code)) << code;
}

TEST(WorkerResult, OnlyAWholeObjectIsAResultAndItsStatusIsTheOutcome) {
  char tmpl[] = "/tmp/ss-protocol-XXXXXX";
  const std::string dir = ::mkdtemp(tmpl);
  const std::string path = attempt_file(dir, kResultFile);
  EXPECT_FALSE(read_result(path));
  std::ofstream(path) << R"({"status": "ok", "metrics": {)";
  EXPECT_FALSE(read_result(path));
  std::ofstream(path) << R"({"status": "unstable", "reason": "overlap"})";
  ASSERT_TRUE(read_result(path));
  EXPECT_EQ(result_outcome(*read_result(path)), RunOutcome::Unstable);
  EXPECT_EQ(result_outcome(nlohmann::json::parse(R"({"status": "ok"})")), RunOutcome::Ok);
  EXPECT_EQ(result_outcome(nlohmann::json::parse(R"({"status": "weird"})")), RunOutcome::Failed);
  EXPECT_EQ(result_outcome(nlohmann::json::parse(R"({"status": 0})")), RunOutcome::Failed);
  EXPECT_EQ(result_outcome(nlohmann::json::object()), RunOutcome::Failed);
  std::filesystem::remove_all(dir);
}
