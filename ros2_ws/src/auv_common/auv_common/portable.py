"""numpy kernels that give the same bits on every x86-64 host with AVX2.

numpy picks its loops for the CPU it runs on when it is imported. On a host with AVX-512 some
float64 loops (``exp`` and ``sin`` among them) run AVX-512 kernels whose last bit can differ
from the AVX2 kernels', and that is enough for the same seed to plan another GA path there and
record another flight. Runs on one host are byte-identical either way; a digest recorded on one
host and checked on another needs the same kernels on both.

:func:`portable_environment` is the environment that turns numpy's AVX-512 loops off in a
child process (``NPY_DISABLE_CPU_FEATURES``, read at numpy's import, so it must be set before
the child starts): ``auv-bench digests`` flies every mission with it, so the shipped digests
hold on any x86-64 host with AVX2. Off x86-64 there is nothing to turn off, and the digests
are not expected to hold.

A pure module (no ROS import).
"""

from __future__ import annotations

from collections.abc import Mapping

VARIABLE = 'NPY_DISABLE_CPU_FEATURES'


def avx512_features() -> list[str]:
    """The AVX-512 features this numpy build dispatches to (none off x86-64)."""
    import numpy as np

    simd = np.show_config(mode='dicts')['SIMD Extensions']
    return [f for f in simd['found'] + simd['not found'] if f.startswith('AVX512')]


def portable_environment(environ: Mapping[str, str]) -> dict[str, str]:
    """The variables to set in a child's ``environ`` so that its numpy uses the loops every
    x86-64 host with AVX2 has: the user's own ``NPY_DISABLE_CPU_FEATURES`` with numpy's
    AVX-512 features added; empty where numpy dispatches to none."""
    features = avx512_features()
    if not features:
        return {}
    own = environ.get(VARIABLE, '').replace(',', ' ').split()
    return {VARIABLE: ' '.join(dict.fromkeys(own + features))}
