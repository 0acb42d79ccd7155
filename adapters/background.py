"""Work that runs beside the caller in a forked child process: the pictures of a large plan draw while
the text outputs are written (matplotlib holds the GIL, so a thread would not run beside them).

:class:`Standby` forks when it is made -- early, so that the child gets ready (imports: matplotlib's
take 0.7 s) while the caller reads its input on the other core -- and later sends it the work and its
arguments pickled.

Only on Linux, where ``fork`` is the platform's way and safe for numpy and matplotlib's Agg; elsewhere,
or where the child fails in any way, the work runs in the caller when its result is asked for, so the
result never depends on the child.
"""
from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
from typing import Callable, NoReturn, TypeVar

__all__ = ["Standby"]

T = TypeVar("T")


def _answer(work: Callable[[], object], write_fd: int) -> NoReturn:
    """In a child: ``work()``'s result (or its exception) pickled into ``write_fd``, then leave without
    the parent's exit handlers (status 1 where even that failed: the caller does the work itself)."""
    code = 0
    try:
        try:
            payload = pickle.dumps((True, work()), protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException as exc:  # noqa: BLE001 - whatever it is, the caller gets it
            payload = pickle.dumps((False, exc), protocol=pickle.HIGHEST_PROTOCOL)
        with os.fdopen(write_fd, "wb") as pipe:
            pipe.write(payload)
    except BaseException:  # noqa: BLE001 - the caller runs the work itself
        code = 1
    finally:
        os._exit(code)


def _answered(read_fd: int, pid: int, work: Callable[[], T]) -> T:
    """In the caller: child ``pid``'s answer from ``read_fd`` (its exception re-raised), or ``work()``
    done here where the child died or its message is broken."""
    with os.fdopen(read_fd, "rb") as pipe:
        data = pipe.read()
    _, status = os.waitpid(pid, 0)
    if status != 0 or not data:
        return work()
    try:
        ok, value = pickle.loads(data)
    except Exception:  # noqa: BLE001 - a broken message: do it here
        return work()
    if not ok:
        raise value
    return value


class Standby:
    """A child forked now that runs ``prepare()`` at once (imports: errors in it are left to the job) and
    then waits for one job, :meth:`run`. Not on Linux, or where the fork fails, the job runs in the caller.
    :meth:`close` ends a child that got no job (the caller failed or did not need it)."""

    def __init__(self, prepare: Callable[[], object]):
        self.pid: int | None = None
        if not sys.platform.startswith("linux"):
            return
        job_r, job_w = os.pipe()
        res_r, res_w = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            for fd in (job_r, job_w, res_r, res_w):
                os.close(fd)
            return
        if pid == 0:  # the child: get ready, wait for the job, run it, send the result, leave
            os.close(job_w)
            os.close(res_r)
            try:
                try:
                    prepare()
                except BaseException:  # noqa: BLE001 - the job fails on its own if it needed it
                    pass
                with os.fdopen(job_r, "rb") as pipe:  # its length first: a later fork may hold the pipe open
                    head = pipe.read(8)
                    data = pipe.read(int.from_bytes(head, "little")) if len(head) == 8 else b""
                if not data:
                    os._exit(0)  # no job came
                work, args = pickle.loads(data)
            except BaseException:  # noqa: BLE001 - the caller runs the work itself
                os._exit(1)
            _answer(lambda: work(*args), res_w)
        os.close(job_r)
        os.close(res_w)
        self.pid, self._job_fd, self._result_fd = pid, job_w, res_r

    def run(self, work: Callable[..., T], *args) -> Callable[[], T]:
        """Send ``work(*args)`` (both pickled) to the child; returns a function that waits for and returns
        its result (the work's own exception re-raised; done in the caller where the child died), with
        ``.abandon()`` to stop and reap the child when the caller will not ask. Once per Standby."""
        if self.pid is None:
            return lambda: work(*args)
        pid, job_fd, result_fd = self.pid, self._job_fd, self._result_fd
        self.pid = None  # the child is the job's now
        try:
            data = pickle.dumps((work, args), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - not picklable: end the child, do it here
            _end(pid, job_fd, result_fd)
            return lambda: work(*args)

        def send() -> None:  # in a thread: the child reads only once it is ready
            try:
                with os.fdopen(job_fd, "wb") as pipe:
                    pipe.write(len(data).to_bytes(8, "little"))
                    pipe.write(data)
            except OSError:
                pass  # the child is gone: result() does the work here
        sender = threading.Thread(target=send, daemon=True)
        sender.start()

        def abandon() -> None:
            """The caller will not ask for the result (it failed): stop the child and reap it."""
            _end(pid, None, result_fd)
            sender.join()

        def result() -> T:
            try:
                return _answered(result_fd, pid, lambda: work(*args))
            finally:
                sender.join()

        result.abandon = abandon  # type: ignore[attr-defined]
        result.pid = pid  # type: ignore[attr-defined]
        return result

    def close(self) -> None:
        """End the child if it got no job (no effect after :meth:`run`)."""
        if self.pid is not None:
            _end(self.pid, self._job_fd, self._result_fd)
            self.pid = None


def _end(pid: int, *fds: int | None) -> None:
    """Kill child ``pid``, close ``fds``, reap it."""
    try:
        os.kill(pid, signal.SIGKILL)
    except OSError:
        pass
    for fd in fds:
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass
    os.waitpid(pid, 0)
