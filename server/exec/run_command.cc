// RunCommand (slurm_executor.h): posix_spawnp with the three standard streams on pipes, fed
// and drained with poll() so neither side can block the other, bounded in time. posix_spawn, not
// fork + exec: the daemon has many threads, and between fork and exec a child may call only
// async-signal-safe functions (execvp's PATH search allocates).
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include "server/exec/slurm_executor.h"

namespace needlerl::server {
namespace {

constexpr auto kCommandTimeout = std::chrono::seconds(60);

struct Pipe {
  int fd[2] = {-1, -1};
  ~Pipe() {
    for (int f : fd)
      if (f >= 0) ::close(f);
  }
  void Close(int i) {
    if (fd[i] >= 0) ::close(fd[i]);
    fd[i] = -1;
  }
};

// Starts argv[0] (looked up in PATH) with the child's ends of the pipes as its standard streams;
// 0 or posix_spawnp's error. The daemon's blocked signals are unblocked in the child and SIGPIPE
// is default again, so the tool behaves as if started from a shell.
int SpawnOnPipes(const std::vector<std::string>& argv, const Pipe& in, const Pipe& out,
                 const Pipe& err, pid_t* pid) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawnattr_t attr;
  posix_spawn_file_actions_init(&actions);
  posix_spawnattr_init(&attr);
  posix_spawn_file_actions_adddup2(&actions, in.fd[0], 0);
  posix_spawn_file_actions_adddup2(&actions, out.fd[1], 1);
  posix_spawn_file_actions_adddup2(&actions, err.fd[1], 2);
  sigset_t none, pipe_default;
  sigemptyset(&none);
  sigemptyset(&pipe_default);
  sigaddset(&pipe_default, SIGPIPE);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setsigdefault(&attr, &pipe_default);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
  const int spawned = ::posix_spawnp(pid, args[0], &actions, &attr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  return spawned;
}

// Appends what is ready on the child's stdout and stderr (fds[0], fds[1]) to `result`, and
// closes a pipe at its end of file or on an error.
void ReadReady(const pollfd fds[2], Pipe& out, Pipe& err, CommandResult& result) {
  char buffer[8192];
  for (int i = 0; i < 2; ++i) {
    if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
    ssize_t n = ::read(fds[i].fd, buffer, sizeof buffer);
    if (n > 0) {
      (i == 0 ? result.out : result.err).append(buffer, static_cast<size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      (i == 0 ? out : err).Close(0);
    }
  }
}

// Writes the next part of `input` to the child's stdin when poll says it may (`ready`); closes
// it once all is written, or on an error. `written` counts what was written so far.
void WriteReady(const pollfd& ready, const std::string& input, size_t& written, Pipe& in) {
  if (ready.fd < 0 || !(ready.revents & (POLLOUT | POLLERR | POLLHUP))) return;
  ssize_t n = ::write(in.fd[1], input.data() + written, input.size() - written);
  if (n > 0) written += static_cast<size_t>(n);
  if (n < 0 || written == input.size()) in.Close(1);
}

// Feeds `input` to child `pid` and collects its output until both output pipes close; a child
// still running after kCommandTimeout is killed (exit_code -1, a note on stderr).
void Exchange(pid_t pid, const std::string& input, Pipe& in, Pipe& out, Pipe& err,
              CommandResult& result) {
  size_t written = 0;
  if (input.empty()) in.Close(1);
  auto deadline = std::chrono::steady_clock::now() + kCommandTimeout;
  while (out.fd[0] >= 0 || err.fd[0] >= 0) {
    pollfd fds[3] = {{out.fd[0], POLLIN, 0}, {err.fd[0], POLLIN, 0}, {in.fd[1], POLLOUT, 0}};
    auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      ::kill(pid, SIGKILL);
      result.exit_code = -1;
      result.err += "\n(killed after " + std::to_string(kCommandTimeout.count()) + " s)";
      break;
    }
    if (::poll(fds, 3, static_cast<int>(left.count())) < 0 && errno != EINTR) break;
    ReadReady(fds, out, err, result);
    WriteReady(fds[2], input, written, in);
  }
}

// Waits for child `pid`: its exit status, or 128 + the signal that ended it.
int WaitExitCode(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace

CommandResult RunCommand(const std::vector<std::string>& argv, const std::string& input) {
  // A tool that exits before reading all of its input must not kill the caller with SIGPIPE.
  static const bool sigpipe_ignored = [] { return ::signal(SIGPIPE, SIG_IGN) != SIG_ERR; }();
  (void)sigpipe_ignored;
  CommandResult result;
  Pipe in, out, err;
  if (argv.empty() || ::pipe2(in.fd, O_CLOEXEC) != 0 || ::pipe2(out.fd, O_CLOEXEC) != 0 ||
      ::pipe2(err.fd, O_CLOEXEC) != 0) {
    return {127, "", "cannot create pipes: " + std::string(std::strerror(errno))};
  }
  pid_t pid = 0;
  if (const int spawned = SpawnOnPipes(argv, in, out, err, &pid); spawned != 0) {
    return {127, "", "cannot execute " + argv[0] + ": " + std::string(std::strerror(spawned))};
  }
  // The child holds its ends now; with ours closed, its exit shows as the end of its output.
  in.Close(0);
  out.Close(1);
  err.Close(1);
  Exchange(pid, input, in, out, err, result);
  const int exit_code = WaitExitCode(pid);
  if (result.exit_code != -1) result.exit_code = exit_code;
  return result;
}

}  // namespace needlerl::server
