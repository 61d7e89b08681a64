"""stdout is for results: what native code prints while a tool works goes to stderr."""

import io
import os
import subprocess
import sys
import textwrap

from auv_common.cli import PipeSafeStdout, emit


def test_native_output_inside_goes_to_stderr_and_stdout_is_itself_after():
    script = textwrap.dedent('''
        import os, sys
        from auv_common.cli import native_output_to_stderr
        print('before', flush=False)               # pending: must not be carried inside
        with native_output_to_stderr():
            os.write(1, b'native\\n')              # as Fast DDS's std::cout would
            print('python inside')
        print('result')
        try:
            with native_output_to_stderr():
                raise RuntimeError('boom')
        except RuntimeError:
            pass
        print('after a failure')
    ''')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                         timeout=30, check=True)
    assert out.stdout.splitlines() == ['before', 'result', 'after a failure']
    assert out.stderr.splitlines() == ['native', 'python inside']


def test_without_stderr_stdout_is_left_as_it_is():
    """2>&-: nowhere to send native output; the tool still works and prints its result."""
    script = textwrap.dedent('''
        import os
        os.close(2)
        from auv_common.cli import native_output_to_stderr
        with native_output_to_stderr():
            os.write(1, b'native\\n')
        print('result')
    ''')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                         timeout=30, check=True)
    assert out.stdout.splitlines() == ['native', 'result']


class _Gone(io.StringIO):
    """A stream whose reader has gone: every write and flush meets a broken pipe."""

    def __init__(self, fd: int | None = None):
        super().__init__()
        self.fd = fd

    def write(self, text):
        raise BrokenPipeError

    def flush(self):
        raise BrokenPipeError

    def fileno(self):
        return super().fileno() if self.fd is None else self.fd


def test_a_broken_pipe_points_stdout_at_devnull_and_writes_report_success(tmp_path):
    fd = os.open(tmp_path / 'out', os.O_WRONLY | os.O_CREAT)
    try:
        safe = PipeSafeStdout(_Gone(fd))
        assert safe.write('result\n') == 7 and safe.reader_gone
        assert os.readlink(f'/proc/self/fd/{fd}') == os.devnull
        safe.writelines(['a', 'b'])
        safe.flush()
        assert safe.getvalue() == ''                     # anything else is the stream's own
    finally:
        os.close(fd)
    # a stream without a descriptor is left as it is, and still reports success
    quiet = PipeSafeStdout(_Gone())
    quiet.flush()
    assert quiet.reader_gone and quiet.write('x') == 1


def test_emit_says_false_once_the_reader_is_gone(monkeypatch, tmp_path):
    fd = os.open(tmp_path / 'out', os.O_WRONLY | os.O_CREAT)
    try:
        monkeypatch.setattr(sys, 'stdout', _Gone(fd))
        assert emit('result') is False
        assert os.readlink(f'/proc/self/fd/{fd}') == os.devnull
        safe = PipeSafeStdout(_Gone(fd))
        monkeypatch.setattr(sys, 'stdout', safe)
        assert emit('result') is False
    finally:
        os.close(fd)
    monkeypatch.setattr(sys, 'stdout', io.StringIO())
    assert emit('result') is True and sys.stdout.getvalue() == 'result\n'
