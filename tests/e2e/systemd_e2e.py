#!/usr/bin/env python3
"""`needlerl serve` under systemd's protocols, with a real binary and no systemd (issue 17).

The readiness datagram (READY=1 on $NOTIFY_SOCKET, abstract namespace) comes once the port
serves, with writable-and-executable memory refused as MemoryDenyWriteExecute= does; the token is the credential $CREDENTIALS_DIRECTORY/token; SIGTERM sends STOPPING=1 and
exits 0. Configuration errors exit 78 and usage errors 2 (RestartPreventExitStatus) without
READY=1, a port in use exits 69 (unavailable: the unit restarts), and a v2 database is backed up before it is migrated.
Usage: systemd_e2e.py PATH/TO/needlerl SOURCE_DIR
"""
import ctypes
import os
import re
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import urllib.error
import urllib.request
from pathlib import Path

BIN, SRC = sys.argv[1], Path(sys.argv[2])
TOKEN = "0123456789abcdef0123456789abcdef"


def fail(message):
    print(f"FAIL: {message}", file=sys.stderr)
    sys.exit(1)


class Notify:
    """The service manager's end: a datagram socket in the abstract namespace."""

    def __init__(self, tag):
        self.name = f"@needlerl-e2e-{tag}-{os.getpid()}"
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind("\0" + self.name[1:])

    def receive(self, timeout_s=60):
        """The next datagram, or None if none comes within timeout_s (a hang, not a race)."""
        self.sock.settimeout(timeout_s)
        try:
            return self.sock.recv(4096).decode()
        except socket.timeout:
            return None


PR_SET_MDWE, PR_MDWE_REFUSE_EXEC_GAIN = 65, 1


def deny_write_execute():
    """In the child before exec: no mapping may become writable and executable (Linux 6.3+;
    inherited across exec), the kernel's own form of the unit's MemoryDenyWriteExecute=true."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_MDWE, PR_MDWE_REFUSE_EXEC_GAIN, 0, 0, 0) != 0:
        os.write(2, b"note: PR_SET_MDWE unsupported here; W^X not enforced\n")


def serve(work, args, creds=None, notify=None, mdwe=False):
    env = {k: v for k, v in os.environ.items() if k not in ("NEEDLERL_TOKEN", "NOTIFY_SOCKET")}
    if creds:
        env["CREDENTIALS_DIRECTORY"] = str(creds)
    if notify:
        env["NOTIFY_SOCKET"] = notify.name
    log = open(work / "daemon.log", "w+")
    cmd = [BIN, "serve", "--workers", "1", "--web", str(SRC / "web"), *args]
    return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                            preexec_fn=deny_write_execute if mdwe else None), log


def expect_exit(work, name, code, args, message, creds=None):
    notify = Notify(name)
    proc, log = serve(work, args, creds, notify)
    rc = proc.wait(timeout=60)
    log.seek(0)
    text = log.read()
    if rc != code:
        fail(f"{name}: exit {rc}, expected {code}:\n{text}")
    if not re.search(message, text):
        fail(f"{name}: the log does not say /{message}/:\n{text}")
    if notify.receive(timeout_s=0.01) is not None:
        fail(f"{name}: READY=1 was sent by a daemon that did not start")
    print(f"ok: {name}: exit {code}, {re.search(message, text).group(0)!r}")


def status(url, token=None):
    request = urllib.request.Request(url)
    if token:
        request.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(request, timeout=30) as answer:
            return answer.status
    except urllib.error.HTTPError as error:
        return error.code


def v2_database(path):
    """A database as a needlerl of schema version 2 left it, with one job."""
    db = sqlite3.connect(path)
    for migration in sorted((SRC / "schema").glob("00[12]_*.sql")):
        db.executescript(migration.read_text())
    db.execute("PRAGMA user_version=2")
    db.execute("INSERT INTO jobs (kind, name, spec, state, created_at, updated_at) "
               "VALUES ('prior', 'kept', '{}', 'succeeded', 1, 1)")
    db.commit()
    db.close()


def main():
    with tempfile.TemporaryDirectory(prefix="needlerl_systemd_") as tmp:
        work = Path(tmp)
        creds = work / "creds"
        creds.mkdir()
        (creds / "token").write_text(TOKEN + "\n")
        data = work / "data"
        data.mkdir()
        v2_database(data / "needlerl.db")

        # Readiness after the store opens and the port binds; the credential is the token.
        notify = Notify("ready")
        proc, log = serve(work, ["--listen", "127.0.0.1:0", "--data", str(data)], creds, notify,
                          mdwe=True)
        try:
            message = notify.receive()
            if message != "READY=1":
                fail(f"the first notification is {message!r}, not READY=1")
            log.seek(0)
            port = re.search(r"listening on http://127\.0\.0\.1:(\d+)", log.read()).group(1)
            url = f"http://127.0.0.1:{port}/api/v1/jobs"
            if status(url) != 401 or status(url, TOKEN) != 200:
                fail(f"after READY=1 the API answers {status(url)} without and "
                     f"{status(url, TOKEN)} with the credential's token")
            print("ok: READY=1 once the API serves (W^X memory denied), behind the credential's token")
            proc.send_signal(signal.SIGTERM)
            message = notify.receive()
            if message != "STOPPING=1":
                fail(f"after SIGTERM the notification is {message!r}, not STOPPING=1")
            if proc.wait(timeout=60) != 0:
                fail(f"SIGTERM: exit {proc.returncode}")
            print("ok: SIGTERM sends STOPPING=1 and exits 0")
        finally:
            if proc.poll() is None:
                proc.kill()

        # The v2 database was backed up, as it was, before the daemon migrated it.
        backups = sorted(data.glob("needlerl.db.v2.*.bak"))
        if len(backups) != 1:
            fail(f"backups after migrating a v2 database: {backups}")
        backup = sqlite3.connect(backups[0])
        if backup.execute("PRAGMA user_version").fetchone()[0] != 2 or \
                backup.execute("SELECT name FROM jobs").fetchall() != [("kept",)]:
            fail(f"{backups[0]} is not the v2 database with its job")
        backup.close()
        print(f"ok: the v2 database was backed up to {backups[0].name} before migrating")

        # A database from a newer needlerl: refused, naming both versions and the backup.
        db = sqlite3.connect(data / "needlerl.db")
        db.execute("PRAGMA user_version=99")
        db.commit()
        db.close()
        expect_exit(work, "newer database", 78, ["--listen", "127.0.0.1:0", "--data", str(data)],
                    r"needlerl\.db is at schema version 99, this needlerl knows up to \d+: use a "
                    r"newer needlerl, or restore the backup \S+\.v2\.\S+\.bak", creds)

        # A short training run under the same W^X rule: the learner's kernels (Eigen, OpenBLAS,
        # AMX) need no writable-and-executable memory.
        spec = work / "spec.json"
        spec.write_text('{"kind": "prior", "preset": "smoke", '
                        '"config": {"total_steps": 1500, "eval_every": 1500}}')
        run = subprocess.run([BIN, "run", str(spec), "--out", str(work / "run")],
                             capture_output=True, text=True, timeout=100,
                             preexec_fn=deny_write_execute)
        if run.returncode != 0 or "succeeded" not in run.stdout:
            fail(f"a training run with W^X memory denied: exit {run.returncode}\n{run.stderr}")
        print("ok: a training run needs no writable-and-executable memory")

        fresh = ["--data", str(work / "fresh")]
        # A bad option is a usage error (2), on which the unit does not restart either.
        expect_exit(work, "bad option", 2, ["--workers=-3", *fresh],
                    r"--workers: must be an integer in \[0, 256\], got '-3'")
        expect_exit(work, "bad listen address", 78, ["--listen", "nowhere", *fresh],
                    r"--listen must be host:port")
        expect_exit(work, "unreadable token file", 78,
                    ["--listen", "127.0.0.1:0", "--token-file", str(work / "absent"), *fresh],
                    r"--token-file '\S+' cannot be read")
        short = work / "short"
        short.mkdir()
        (short / "token").write_text("short\n")
        expect_exit(work, "short credential", 78, ["--listen", "127.0.0.1:0", *fresh],
                    r"the credential '\S+/token': the token must be at least 16", short)
        (work / "a_file").write_text("")
        expect_exit(work, "data directory is a file", 78,
                    ["--listen", "127.0.0.1:0", "--data", str(work / "a_file")],
                    r"cannot create data directory")
        with socket.socket() as taken:
            taken.bind(("127.0.0.1", 0))
            taken.listen()
            expect_exit(work, "port in use", 69,
                        ["--listen", f"127.0.0.1:{taken.getsockname()[1]}", *fresh],
                        r"port \d+ is in use")


if __name__ == "__main__":
    main()
