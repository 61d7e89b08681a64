"""stdout is for results: what native code prints while a tool works goes to stderr."""

import subprocess
import sys
import textwrap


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
