"""A ``--scheduler`` that is not a Dask scheduler is refused with one line naming what is
wrong, not an "out of memory" from a frame length read out of another protocol's greeting,
and not a wait without end on a server that accepts and stays silent."""

import socket
import threading

import pytest

from analysis.experiment.scheduler import Scheduler, SchedulerError

pytest.importorskip("distributed")


class _Server:
    """A TCP server on a free loopback port: it greets every connection with ``banner``
    (as an SSH or SMTP server speaks first) or, with ``None``, stays silent."""

    def __init__(self, banner: bytes | None) -> None:
        self.banner = banner
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.held: list[socket.socket] = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:  # closed
                return
            self.held.append(conn)
            if self.banner is not None:
                try:
                    conn.sendall(self.banner)
                except OSError:
                    pass

    def close(self) -> None:
        self.sock.close()
        for c in self.held:
            c.close()


@pytest.fixture
def ssh_server():
    server = _Server(b"SSH-2.0-OpenSSH_9.2p1 Debian-2\r\n")
    yield server
    server.close()


@pytest.fixture
def silent_server():
    server = _Server(None)
    yield server
    server.close()


def test_a_server_that_speaks_another_protocol_is_not_taken_for_a_scheduler(ssh_server):
    sched = Scheduler(f"tcp://127.0.0.1:{ssh_server.port}", option="--scheduler")
    with pytest.raises(SchedulerError) as info:
        sched.start()
    message = str(info.value)
    assert "does not speak Dask's protocol" in message and "SSH-2.0" in message, message
    assert f"127.0.0.1:{ssh_server.port}" in message and "\n" not in message


def test_an_http_server_is_refused_after_the_connect_timeout():
    """An HTTP server waits for a request (a Dask scheduler speaks first): the probe gives
    up after the timeout, where distributed's client would wait for ever."""
    import http.server

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                            http.server.BaseHTTPRequestHandler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        sched = Scheduler(f"tcp://127.0.0.1:{httpd.server_address[1]}", connect_timeout_s=1.0,
                          option="--scheduler")
        with pytest.raises(SchedulerError) as info:
            sched.start()
    finally:
        httpd.shutdown()
        httpd.server_close()
    assert "no Dask scheduler answered within 1 s" in str(info.value), str(info.value)


def test_a_server_that_never_answers_is_refused_after_the_connect_timeout(silent_server):
    sched = Scheduler(f"tcp://127.0.0.1:{silent_server.port}", connect_timeout_s=1.0,
                      option="--scheduler")
    with pytest.raises(SchedulerError) as info:
        sched.start()
    assert "no Dask scheduler answered within 1 s" in str(info.value), str(info.value)


def test_the_cli_says_so_in_one_line_before_any_work(ssh_server, tmp_path, capsys):
    from analysis.table1 import main

    out = tmp_path / "t1"
    code = main(["--scheduler", f"tcp://127.0.0.1:{ssh_server.port}", "--trials", "1",
                 "--sizes", "5", "--algorithms", "hybrid", "--out", str(out),
                 "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and err[0].startswith("error: --scheduler"), err
    assert "Dask's protocol" in err[0]
    assert not (out / "table1.md").exists() and not any(out.glob("**/*.parquet"))


def test_a_real_dask_scheduler_gets_past_the_probe():
    """The probe reads a real scheduler's first eight bytes as a plausible length: with no
    worker, the connection goes through and only the wait for a worker fails."""
    import distributed

    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://",
                                  host="127.0.0.1", scheduler_port=0,
                                  dashboard_address="127.0.0.1:0", silence_logs=50) as cluster:
        sched = Scheduler(cluster.scheduler_address, connect_timeout_s=1.0,
                          option="--scheduler")
        with pytest.raises(SchedulerError) as info:
            sched.start()
    assert "has no worker after 1 s" in str(info.value), str(info.value)
