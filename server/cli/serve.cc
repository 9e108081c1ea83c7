#include "server/cli/serve.h"
#include "server/common/data_paths.h"
#include "server/jobs/job_service.h"

#include <fcntl.h>
#include <httplib.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <iostream>
#include <thread>

#include "server/api/http_api.h"
#include "server/common/files.h"
#include "server/common/install_paths.h"
#include "server/common/log.h"
#include "server/common/notify.h"
#include "server/exec/slurm_executor.h"
#include "server/exec/workers.h"
#include "server/http/httplib_adapter.h"
#include "server/store/store.h"

namespace needlerl::server {

namespace fs = std::filesystem;

namespace {

constexpr auto kShutdownGrace = std::chrono::seconds(20);

int g_signal_pipe[2] = {-1, -1};

// Async-signal-safe: one byte, the signal's number, to the pipe the signal thread reads.
void OnStopSignal(int sig) {
  const int saved = errno;
  unsigned char byte = static_cast<unsigned char>(sig);
  [[maybe_unused]] ssize_t n = ::write(g_signal_pipe[1], &byte, 1);
  errno = saved;
}

struct FdGuard {
  int fd = -1;
  ~FdGuard() {
    if (fd >= 0) ::close(fd);
  }
};

// Drops the newline (and spaces) a token file usually ends with.
void TrimLineEnd(std::string& token) {
  while (!token.empty() && (token.back() == '\n' || token.back() == '\r' || token.back() == ' ')) {
    token.pop_back();
  }
}

// The token in the file at `path`, at least 16 characters; `source` names it in errors.
Result<std::string> ReadToken(const std::string& path, const std::string& source) {
  Result<std::string> bytes = ReadWholeFile(path);
  if (!bytes.ok()) return IoError(source + " cannot be read");
  std::string token = std::move(bytes).value();
  TrimLineEnd(token);
  if (token.size() < 16) {
    return InvalidArgumentError(source + ": the token must be at least 16 characters");
  }
  return token;
}

}  // namespace

std::optional<ListenAddress> ParseListen(const std::string& text) {
  size_t colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0) return std::nullopt;
  ListenAddress out;
  out.host = text.substr(0, colon);
  if (out.host.size() > 2 && out.host.front() == '[' && out.host.back() == ']') {
    out.host = out.host.substr(1, out.host.size() - 2);
  }
  std::string port = text.substr(colon + 1);
  if (port.empty() || port.size() > 5 ||
      port.find_first_not_of("0123456789") != std::string::npos) {
    return std::nullopt;
  }
  out.port = std::stoi(port);
  if (out.port > 65535) return std::nullopt;
  return out;
}

bool IsLoopback(const std::string& host) {
  return host == "127.0.0.1" || host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

Result<std::string> LoadToken(const std::string& token_file) {
  if (!token_file.empty()) return ReadToken(token_file, "--token-file '" + token_file + "'");
  // The credential systemd passes a unit with LoadCredential=token:FILE, readable by the
  // service alone whatever FILE's owner and mode.
  if (const char* dir = std::getenv("CREDENTIALS_DIRECTORY"); dir && *dir) {
    const fs::path credential = fs::path(dir) / "token";
    if (fs::exists(credential)) {
      return ReadToken(credential.string(), "the credential '" + credential.string() + "'");
    }
  }
  std::string token;
  if (const char* env = std::getenv("NEEDLERL_TOKEN")) token = env;
  TrimLineEnd(token);
  return token;
}

namespace {

// The daemon's id, made once and kept in DATA/daemon_id: every Slurm job it submits carries it,
// so a restarted daemon recognises its own jobs (and no other daemon's).
Result<std::string> DaemonId(const fs::path& data) {
  const fs::path path = data_paths::DaemonId(data);
  if (const Result<std::string> bytes = ReadWholeFile(path); bytes.ok()) {
    std::string id = bytes->substr(0, bytes->find_first_of("\r\n"));
    if (!id.empty() && id.size() <= 32 &&
        id.find_first_not_of("0123456789abcdefghijklmnopqrstuvwxyz") == std::string::npos) {
      return id;
    }
    return InvalidArgumentError("'" + path.string() +
                                "' must hold a daemon id (1-32 of [0-9a-z]), got '" + id + "'");
  }
  unsigned char raw[6];
  std::ifstream urandom("/dev/urandom", std::ios::binary);
  urandom.read(reinterpret_cast<char*>(raw), sizeof raw);
  std::string id;
  for (unsigned char c : raw) id += "0123456789abcdef"[c >> 4], id += "0123456789abcdef"[c & 15];
  const Status written = WriteFileAtomic(path, id + "\n");
  if (!urandom || !written.ok()) {
    return IoError("cannot create the daemon id in '" + path.string() + "': " + written.message());
  }
  return id;
}

std::string Tool(const std::string& flag, const char* env, const char* fallback) {
  if (!flag.empty()) return flag;
  const char* value = std::getenv(env);
  return value && *value ? value : fallback;
}

Result<SlurmOptions> MakeSlurmOptions(const ServeOptions& options, const fs::path& data,
                                      const std::string& host, int port) {
  SlurmOptions slurm;
  Result<std::string> id = DaemonId(data);
  if (!id.ok()) return id.status();
  slurm.daemon_id = std::move(id).value();
  slurm.server_url = options.slurm_server_url;
  if (slurm.server_url.empty()) {
    std::string reach = host;
    if (host == "0.0.0.0" || host == "::" || host.empty()) {
      char name[256] = {};
      ::gethostname(name, sizeof name - 1);
      reach = name;
    }
    if (reach.find(':') != std::string::npos) reach = "[" + reach + "]";
    slurm.server_url = "http://" + reach + ":" + std::to_string(port);
  }
  std::error_code ec;
  slurm.needlerl_path = fs::read_symlink("/proc/self/exe", ec).string();
  if (ec) return IoError("cannot find this binary's path for the batch script: " + ec.message());
  if (!options.token_file.empty()) slurm.token_file = fs::absolute(options.token_file).string();
  slurm.partition = options.slurm_partition;
  slurm.cpus_per_job = options.slurm_cpus_per_job;
  slurm.sbatch = Tool(options.sbatch, "NEEDLERL_SBATCH", "sbatch");
  slurm.squeue = Tool(options.squeue, "NEEDLERL_SQUEUE", "squeue");
  slurm.scancel = Tool(options.scancel, "NEEDLERL_SCANCEL", "scancel");
  if (!options.slurm_template.empty()) {
    Result<std::string> script = ReadWholeFile(options.slurm_template);
    if (!script.ok()) {
      return IoError("--slurm-template '" + options.slurm_template + "' cannot be read");
    }
    slurm.batch_template = std::move(script).value();
  }
  slurm.data_dir = fs::absolute(data);
  slurm.poll = std::chrono::milliseconds(options.slurm_poll_s > 0
                                             ? static_cast<int64_t>(options.slurm_poll_s * 1000)
                                             : int64_t{options.slurm_poll_ms});
  slurm.sacct = Tool("", "NEEDLERL_SACCT", "sacct");
  slurm.scontrol = Tool("", "NEEDLERL_SCONTROL", "scontrol");
  slurm.time_limit = options.slurm_time;
  slurm.mem = options.slurm_mem;
  slurm.account = options.slurm_account;
  slurm.qos = options.slurm_qos;
  slurm.signal_lead_s = options.slurm_signal_lead_s;
  slurm.max_submitted = options.slurm_max_in_flight;
  slurm.array_parallel = options.slurm_array_parallel;
  // Jobs waiting in Slurm's queue hold their lease through the passes: a few passes' worth.
  slurm.pending_lease_s = std::max(slurm.pending_lease_s, 4.0 * slurm.poll.count() / 1000.0);
  return slurm;
}

// The log as --log-level and --log-format say; false (with a message) for a name neither knows
// (main.cc checks them; this is for other callers).
bool InitLog(const ServeOptions& options) {
  const std::optional<log::Level> level = log::ParseLevel(options.log_level);
  const std::optional<log::Format> format = log::ParseFormat(options.log_format);
  if (!level || !format) {
    std::cerr << "needlerl serve: "
              << (level ? "--log-format must be text or json, got '" + options.log_format
                        : "--log-level must be trace, debug, info, warn, error or off, got '" +
                              options.log_level)
              << "'\n";
    return false;
  }
  log::Init({*level, *format, nullptr});
  return true;
}

// Why the port could not be bound, from bind's errno.
std::string ListenFailure(const std::string& listen, int port, int bind_errno) {
  std::string out = "needlerl serve: cannot listen on " + listen;
  if (bind_errno == EADDRINUSE) {
    out += ": port " + std::to_string(port) + " is in use (another daemon or program)";
  } else if (bind_errno != 0) {
    out += " (port " + std::to_string(port) + "): " + std::strerror(bind_errno);
  }
  return out;
}

// The address to listen on and the token, from `options`; 0, or the exit code after logging why
// they are unusable (a token is required off loopback).
int ListenAndToken(const ServeOptions& options, ListenAddress* address, std::string* token) {
  auto parsed = ParseListen(options.listen);
  if (!parsed) {
    log::Error("needlerl serve: --listen must be host:port, got '" + options.listen + "'");
    return kExitConfig;
  }
  *address = *parsed;
  Result<std::string> loaded = LoadToken(options.token_file);
  if (!loaded.ok()) {
    log::Error("needlerl serve: " + loaded.status().message());
    return kExitConfig;
  }
  *token = std::move(loaded).value();
  if (!IsLoopback(address->host) && token->empty()) {
    log::Error("needlerl serve: refusing to listen on " + address->host +
               " (not loopback) without a token; pass --token-file or set NEEDLERL_TOKEN");
    return kExitConfig;
  }
  return 0;
}

// Creates the data directory and takes its lock (held by `lock` until the daemon ends); 0, or
// the exit code after logging why not. One daemon per data directory: then every lease held by
// a local worker at start belongs to a daemon that died, and its job can be requeued at once.
int LockDataDir(const fs::path& data, FdGuard* lock) {
  std::error_code ec;
  fs::create_directories(data_paths::CheckpointsDir(data), ec);
  fs::create_directories(data_paths::EpisodesDir(data), ec);
  if (ec) {
    log::Error("needlerl serve: cannot create data directory '" + data.string() +
               "': " + ec.message());
    return kExitConfig;
  }
  lock->fd = ::open(data_paths::Lock(data).c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock->fd < 0) {
    log::Error("needlerl serve: data directory '" + data.string() +
               "' is not writable: cannot open needlerl.lock: " + std::strerror(errno));
    return kExitConfig;
  }
  if (::flock(lock->fd, LOCK_EX | LOCK_NB) != 0) {
    log::Error("needlerl serve: data directory '" + data.string() +
               "' is in use by another daemon (lock file needlerl.lock)");
    return exit_code::kUnavailable;
  }
  return 0;
}

// Every connection and event stream is a descriptor: as many as the hard limit allows.
void RaiseFileLimit() {
  rlimit files{};
  if (::getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur < files.rlim_max) {
    files.rlim_cur = files.rlim_max;
    ::setrlimit(RLIMIT_NOFILE, &files);
  }
}

// SIGTERM and SIGINT reach a handler that only writes the signal to a pipe, read by one thread.
// (Blocking them and sigwait is not enough: threads started before main, such as OpenBLAS's
// pool, do not block them, and one delivered there killed the daemon without a shutdown.)
// SIGPIPE is ignored. 0, or the exit code after logging why not.
int InstallStopHandler() {
  if (::pipe2(g_signal_pipe, O_CLOEXEC) != 0) {
    log::Error(std::string("needlerl serve: cannot create the signal pipe: ") +
               std::strerror(errno));
    return exit_code::kUnavailable;
  }
  struct sigaction on_stop {};
  on_stop.sa_handler = OnStopSignal;
  sigemptyset(&on_stop.sa_mask);
  ::sigaction(SIGTERM, &on_stop, nullptr);
  ::sigaction(SIGINT, &on_stop, nullptr);
  ::signal(SIGPIPE, SIG_IGN);
  return 0;
}

// Opens the store into `store` and requeues the jobs the last daemon left running; 0, or the
// exit code after logging why not. A store that cannot be opened (not writable, not a database,
// migrated by a newer needlerl) does not open on a retry either.
int OpenStore(const fs::path& data, std::optional<Store>* store) {
  try {
    store->emplace(data_paths::Database(data).string());
  } catch (const DbError& e) {
    log::Error(std::string("needlerl serve: ") + e.what());
    return kExitConfig;
  }
  // Local workers' jobs and study summaries run in this process: any still running were cut
  // off when the last daemon stopped.
  const int recovered = (*store)->queue().RecoverAfterRestart("local:") +
                        (*store)->queue().RecoverAfterRestart(kStudyOwnerPrefix);
  if (recovered > 0) {
    log::Warn("requeued " + std::to_string(recovered) +
                  " interrupted job(s) (running when the last daemon stopped)",
              {{"jobs", recovered}});
  }
  return 0;
}

// Binds `http` to the address (port 0: any free one); the port, or -1 after logging why not.
int BindPort(GuardedServer& http, const std::string& listen, const ListenAddress& address) {
  int port = address.port;
  errno = 0;
  if (port == 0) {
    port = http.bind_to_any_port(address.host);
  } else if (!http.bind_to_port(address.host, port)) {
    port = -1;
  }
  if (port < 0) log::Error(ListenFailure(listen, address.port, errno));
  return port;
}

// The executor --executor names, and in `note` how the start-up line describes it; nullptr after
// logging why it cannot be made.
std::unique_ptr<Executor> MakeExecutor(const ServeOptions& options, const fs::path& data,
                                       const std::string& host, int port, Store& store,
                                       JobRunner& runner, std::string* note) {
  if (options.executor == "slurm") {
    Result<SlurmOptions> slurm = MakeSlurmOptions(options, data, host, port);
    if (!slurm.ok()) {
      log::Error("needlerl serve: " + slurm.status().message());
      return nullptr;
    }
    *note = "the slurm executor (daemon id " + slurm->daemon_id + ", steps report to " +
            slurm->server_url + ")";
    return std::make_unique<SlurmExecutor>(store, std::move(*slurm));
  }
  WorkerOptions wopts;
  wopts.workers =
      options.workers > 0 ? options.workers : std::max(1u, std::thread::hardware_concurrency());
  wopts.data_dir = data;
  wopts.threads_per_job = options.threads_per_job;
  wopts.nice = options.worker_nice;
  wopts.owner_prefix = "local:" + std::to_string(::getpid()) + ":";
  *note = std::to_string(wopts.workers) + " worker(s)";
  return std::make_unique<WorkerPool>(store, runner, wopts);
}

ApiOptions MakeApiOptions(const ServeOptions& options, const std::string& host,
                          const std::string& token, const fs::path& data) {
  ApiOptions aopts;
  aopts.token = token;
  aopts.server_names = options.server_name;
  if (!IsLoopback(host)) {
    // Reached from other machines by this one's name, too.
    char name[256] = {};
    if (::gethostname(name, sizeof name - 1) == 0 && name[0]) aopts.server_names.push_back(name);
  }
  aopts.allowed_origins = options.allow_origin;
  aopts.max_queued = options.max_queued;
  aopts.max_streams = options.max_streams;
  aopts.max_streams_per_client = options.max_streams_per_client;
  aopts.trust_proxy = options.trust_proxy;
  aopts.data_dir = data;
  aopts.web_dir = options.web_dir.empty() ? DefaultWebDir() : options.web_dir;
  return aopts;
}

// Logs the start-up line (and a token batch steps cannot read) and tells systemd the daemon is
// ready: the store is open and migrated, the port accepts connections, jobs are dispatched.
void AnnounceReady(const ServeOptions& options, const std::string& token, const std::string& host,
                   int port, const Executor& executor, const std::string& executor_note,
                   const fs::path& data, const std::string& web_dir) {
  if (options.executor == "slurm" && options.token_file.empty() && !token.empty() &&
      !std::getenv("NEEDLERL_TOKEN")) {
    log::Warn(
        "the token came from a credential, which batch steps cannot read: pass "
        "--token-file with a token file the compute nodes share (deploy/slurm/README.md)");
  }
  log::Info("listening on http://" + host + ":" + std::to_string(port) + " with " + executor_note +
                ", data in " + data.string() + (token.empty() ? "" : ", token required"),
            {{"port", port}, {"executor", executor.name()}, {"data", data.string()}});
  if (!HasDashboard(web_dir)) {
    log::Warn("the dashboard is not installed: no index.html in " +
                  (web_dir.empty() ? std::string("any default place (install_paths.h)")
                                   : "'" + web_dir + "'") +
                  "; / serves a placeholder page, the API works (--web DIR names the "
                  "dashboard's directory)",
              {{"web", web_dir}});
  }
  if (std::string e = NotifyServiceManager("READY=1"); !e.empty()) log::Warn(e);
}

// The signal thread: waits for a signal's byte on the pipe, then ends the event streams and
// the HTTP server's listen(); `signalled` says a signal came.
void StopOnSignal(Api& api, GuardedServer& http, std::atomic<bool>& signalled) {
  unsigned char sig = 0;
  while (::read(g_signal_pipe[0], &sig, 1) < 0 && errno == EINTR) {
  }
  signalled = true;
  NotifyServiceManager("STOPPING=1");
  log::Info("signal " + std::to_string(sig) + "; stopping (running jobs checkpoint and requeue)",
            {{"signal", sig}});
  api.StopStreams();
  http.stop();
}

// Workers stop at their jobs' next step boundary; a run that does not return in time is left
// to the next start, which requeues it from its last checkpoint (the process exits at once).
void StopExecutor(Executor& executor) {
  auto stopped = std::async(std::launch::async, [&] { executor.Stop(); });
  if (stopped.wait_for(kShutdownGrace) != std::future_status::ready) {
    log::Error("workers did not stop within " + std::to_string(kShutdownGrace.count()) +
               " s; exiting anyway (the next start requeues their jobs)");
    std::_Exit(1);
  }
}

}  // namespace

int ServeWith(const ServeOptions& options, JobRunner& runner) {
  // Configuration, the data directory, the process: each step logs why it failed.
  if (!InitLog(options)) return kExitConfig;
  ListenAddress address;
  std::string token;
  if (int code = ListenAndToken(options, &address, &token); code != 0) return code;
  const fs::path data = options.data_dir.empty() ? DefaultDataDir() : options.data_dir;
  FdGuard lock;
  if (int code = LockDataDir(data, &lock); code != 0) return code;
  RaiseFileLimit();
  if (int code = InstallStopHandler(); code != 0) return code;
  std::optional<Store> store;
  if (int code = OpenStore(data, &store); code != 0) return code;

  // The port, then the executor (a Slurm one tells its steps the bound port), then the API.
  ConnectionOptions connections;
  connections.header_timeout =
      std::chrono::milliseconds(static_cast<int64_t>(options.header_timeout_s * 1000));
  GuardedServer http(connections);
  const int port = BindPort(http, options.listen, address);
  if (port < 0) return exit_code::kUnavailable;
  std::string executor_note;
  std::unique_ptr<Executor> executor =
      MakeExecutor(options, data, address.host, port, *store, runner, &executor_note);
  if (!executor) return kExitConfig;
  ApiOptions api_options = MakeApiOptions(options, address.host, token, data);
  const std::string web_dir = api_options.web_dir.string();
  Api api(*store, runner, executor.get(), std::move(api_options));
  api.Register(http);
  executor->Start();
  AnnounceReady(options, token, address.host, port, *executor, executor_note, data, web_dir);

  // Serve until a signal (or a socket error) ends listen(), then stop the executor.
  std::atomic<bool> signalled{false};
  std::thread signal_thread([&] { StopOnSignal(api, http, signalled); });
  http.listen_after_bind();
  StopExecutor(*executor);
  // listen() can also end without a signal (a socket error): then wake the signal thread.
  if (!signalled) OnStopSignal(SIGTERM);
  signal_thread.join();
  log::Info("stopped");
  return 0;
}

}  // namespace needlerl::server
