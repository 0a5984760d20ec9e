"""The scalar build of proxsuite's QP solver (``proxqp``): its answers do not depend on the heap layout.

Every quadteam QP (the coordinator's allocation, the A1's MPC) is solved through this module: import
``proxqp`` from here, never ``proxsuite`` directly, so that lockstep runs are bit-for-bit repeatable.

Why. ``import proxsuite`` picks, by CPU, an AVX-512 or AVX2 build of its bindings over the scalar one. The
vectorized builds give answers that differ in the last bits from one process to the next for the same inputs:
their workspace (e.g. the LDLT factor, whose ``SimdAlignedSystemAlloc`` asks for ``min(alignof(max_align_t),
SIMD width)`` = 16 bytes where AVX needs 32) is only as aligned as ``malloc`` happens to make it, and Eigen's
vectorized kernels on proxsuite's ``Eigen::Unaligned`` maps choose where their packets start from the runtime
address, so the order of the floating-point sums, and so the rounding, follows the heap layout. Measured on
``scenarios/ci/adaptive_drop.toml`` (three pushers, in-process): the same QP, inputs copied byte for byte,
gave two different solutions over 200 fresh solves in one process as other allocations moved the heap; the
first 8 s of the scenario ended in four different states over eight processes (up to 3e-11 m apart, 2e-6 m
after the whole 14 s), and an A1 trotting 8 s in two. Forcing every ``malloc`` to 32-byte alignment (an
LD_PRELOAD shim) made the AVX2 build repeatable, whatever the freed memory held: it is the alignment, not
uninitialised memory. The scalar build works with SSE2 packets of 16 bytes, an alignment ``malloc`` always
gives (and offsets within its blocks are the same in every process), so its answers depend on the inputs only;
the cost is small on these little dense QPs (on a loaded 2-core machine, the A1 MPC's QP median 0.30-0.45 ms
against 0.24-0.31 ms with AVX2, the allocation's 0.17 ms against 0.18-0.30 ms).

How. ``proxsuite/__init__`` asks ``proxsuite.instructionset`` which build to load; this module answers "no
AVX" for that one import. The choice is per process and cannot be undone: two builds cannot be loaded together
(their nanobind types clash), so if something imported proxsuite before this module, whatever it loaded stays,
and a warning says that the run is not repeatable.
"""

from __future__ import annotations

import sys
import types
import warnings

VECTORIZED_BUILDS = ("proxsuite.proxsuite_pywrap_avx512", "proxsuite.proxsuite_pywrap_avx2")


def _import_scalar_proxsuite() -> types.ModuleType:
    if "proxsuite" not in sys.modules:
        no_simd = types.ModuleType("proxsuite.instructionset")
        no_simd.has_AVX512F = no_simd.has_AVX2 = lambda: False  # type: ignore[attr-defined]
        real = sys.modules.get("proxsuite.instructionset")
        sys.modules["proxsuite.instructionset"] = no_simd
        try:
            import proxsuite
        finally:  # the real module stays importable for anyone who asks for it
            if real is None:
                del sys.modules["proxsuite.instructionset"]
            else:
                sys.modules["proxsuite.instructionset"] = real
            if getattr(sys.modules.get("proxsuite"), "instructionset", None) is no_simd:
                del sys.modules["proxsuite"].instructionset
    import proxsuite

    loaded = [name for name in VECTORIZED_BUILDS if name in sys.modules]
    if loaded:
        warnings.warn(
            f"proxsuite was imported before protocol.qp and loaded {loaded[0]}: its QP answers depend on the "
            "heap layout, so runs are not bit-for-bit repeatable (import protocol.qp first)",
            RuntimeWarning,
            stacklevel=2,
        )
    return proxsuite


def loaded_build() -> str:
    """The name of the proxsuite bindings this process uses (``proxsuite_pywrap`` is the scalar build)."""
    for name in VECTORIZED_BUILDS:
        if name in sys.modules:
            return name.rsplit(".", 1)[-1]
    return "proxsuite_pywrap"


proxqp = _import_scalar_proxsuite().proxqp
"""``proxsuite.proxqp`` of the scalar build: ``proxqp.dense.QP``, ``proxqp.InitialGuess``..."""
