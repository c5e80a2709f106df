"""Compiled virtual Thompson-sampling runs for the bandit's value estimates (logit-normal).

One lane is one of the ``k`` virtual runs, simulated as a pair: run 0 pulls among the real
arms, run 1 also has the virtual new arm. Arm ``a``'s Thompson key at step ``t`` is the
log-odds sample ``ψ(s+1) - ψ(f+1) + sqrt(ψ'(s+1) + ψ'(f+1)) · z`` (the normal matching the
log-odds of ``Beta(s+1, f+1)`` in mean and variance; argmax is unchanged by the monotone
log-odds map). ``z`` is a 16-bit normal quantile and the outcome uniform has 24 bits; both
come from a counter-based hash of ``(seed, lane, step, arm)``, so the two runs of a pair see
the same numbers (common random numbers) and the result does not depend on how lanes are
split over threads.

Compiled with numba: a decision simulates ``2 · k · T`` steps over every arm, which numpy
can only do one vectorised step at a time.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

# numba's default layer here, GNU OpenMP, kills a process that forks after using it (a user's
# fork-based multiprocessing pool, say); the fork-safe layers don't.
numba.config.THREADING_LAYER = "forksafe"  # type: ignore[attr-defined]

_M1 = np.uint64(0xBF58476D1CE4E5B9)  # splitmix64's finaliser constants
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_LOWEST_KEY = np.float32(-3.0e38)  # below any key; fastmath rules out infinities
_LANES = 64  # virtual runs simulated together by one thread
_NEVER = np.float32(-1.0e38)  # the key of run 0's absent new arm: above _LOWEST_KEY only


@numba.njit(inline="always")
def _mix(x: np.uint64) -> np.uint64:
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


@numba.njit(inline="always")
def _keep_larger(
    best_key: NDArray[np.float32],
    best_arm: NDArray[np.int64],
    loc: NDArray[np.float32],
    scale: NDArray[np.float32],
    z: NDArray[np.float32],
    arm: int,
) -> None:
    # lane by lane, branch-free (vectorised): the first maximum wins
    for j in range(best_key.shape[0]):
        key = loc[j] + scale[j] * z[j]
        better = key > best_key[j]
        best_key[j] = key if better else best_key[j]
        best_arm[j] = arm if better else best_arm[j]


@numba.njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def logit_normal_runs(
    successes: NDArray[np.int64],
    failures: NDArray[np.int64],
    truth: NDArray[np.float32],
    psi: NDArray[np.float32],
    psi1: NDArray[np.float32],
    normal_table: NDArray[np.float32],
    seed: np.uint64,
    steps: int,
    window: int,
    first_lane: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Simulate ``k`` paired virtual runs of ``steps`` Thompson-sampling pulls.

    Args:
        successes: ``(n_arms,)`` int64 successes of the real arms.
        failures: ``(n_arms,)`` int64 failures of the real arms.
        truth: ``(k, n_arms + 1)`` float32 true success rates per lane; the last column is the
            virtual new arm's. Its row ``i`` is lane ``first_lane + i``.
        psi: ``ψ(c + 1)`` for counts ``c`` up to the largest count plus ``steps``.
        psi1: ``ψ'(c + 1)`` for the same counts.
        normal_table: standard-normal quantiles at ``(i + 1/2) / 2**16``.
        seed: the counter-based hash's seed (``numpy.uint64``).
        steps: pulls per run (at least 1).
        window: the last ``window`` steps whose rewards are summed into ``tail``.
        first_lane: the number of the first lane; lane ``i`` draws the same random numbers
            whichever call simulates it, so the lanes can be simulated a chunk at a time.

    Returns:
        ``(total, before_last, tail)``, each ``(2, k)``: expected successes after all steps
        and after one fewer, and the reward summed over the last ``window`` steps; row 0 is
        the run without the new arm.
    """
    n_real = successes.shape[0]
    n_arms = n_real + 1  # the virtual new arm is the last, in run 1 only
    k = truth.shape[0]
    total = np.zeros((2, k))
    before_last = np.zeros((2, k))
    tail = np.zeros((2, k))
    n_blocks = (k + _LANES - 1) // _LANES
    for block in numba.prange(n_blocks):
        # lanes are the innermost axis, so the argmax over arms runs on vectors of lanes
        first = block * _LANES
        width = min(_LANES, k - first)
        s = np.empty((2, n_arms, width), np.int32)
        f = np.empty((2, n_arms, width), np.int32)
        loc = np.empty((2, n_arms, width), np.float32)
        scale = np.empty((2, n_arms, width), np.float32)
        var = np.empty((2, n_arms, width), np.float32)
        for r in range(2):
            for a in range(n_arms):
                for j in range(width):
                    s[r, a, j] = successes[a] if a < n_real else 1  # a new arm starts at 1/0
                    f[r, a, j] = failures[a] if a < n_real else 0
                    loc[r, a, j] = psi[s[r, a, j]] - psi[f[r, a, j]]
                    var[r, a, j] = psi1[s[r, a, j]] + psi1[f[r, a, j]]
                    scale[r, a, j] = np.sqrt(var[r, a, j])
        loc[0, n_real, :] = _NEVER  # run 0 has no new arm
        scale[0, n_real, :] = 0.0
        lane_key = np.empty(width, np.uint64)
        base = np.empty(width, np.uint64)
        bits = np.empty(width, np.uint64)
        n_groups = (n_arms + 3) // 4
        for j in range(width):
            lane_key[j] = _mix(seed ^ (np.uint64(first_lane + first + j) * _GOLDEN))
        z = np.empty((n_arms, width), np.float32)
        best_key = np.empty((2, width), np.float32)
        best_arm = np.empty((2, width), np.int64)
        block_truth = np.ascontiguousarray(truth[first : first + width].T)  # (n_arms, width)
        u = np.empty(width, np.float32)
        reward = np.empty((2, width), np.float32)
        block_total = np.zeros((2, width))
        block_before_last = np.zeros((2, width))
        block_tail = np.zeros((2, width))
        for t in range(steps):
            for j in range(width):
                base[j] = _mix(lane_key[j] + np.uint64(t) * _GOLDEN)
            for group in range(n_groups):  # one 64-bit hash gives four quantile indices
                for j in range(width):
                    bits[j] = _mix(base[j] + np.uint64(group + 1))
                for a in range(4 * group, min(4 * group + 4, n_arms)):
                    shift = np.uint64(16 * (a % 4))
                    for j in range(width):
                        z[a, j] = normal_table[(bits[j] >> shift) & np.uint64(0xFFFF)]
            for r in range(2):
                best_key[r, :] = _LOWEST_KEY
                best_arm[r, :] = 0
                for a in range(n_arms):
                    _keep_larger(best_key[r], best_arm[r], loc[r, a], scale[r, a], z[a], a)
            for j in range(width):
                u[j] = np.float32(base[j] >> np.uint64(40)) * np.float32(1.0 / 16777216.0)
            for r in range(2):
                for j in range(width):
                    arm = best_arm[r, j]
                    reward[r, j] = block_truth[arm, j]
                    if u[j] < reward[r, j]:  # ψ(c + 1) = ψ(c) + 1/c, ψ'(c + 1) = ψ'(c) - 1/c²
                        step = np.float32(1.0) / np.float32(s[r, arm, j] + 1)
                        s[r, arm, j] += 1
                        loc[r, arm, j] += step
                    else:
                        step = np.float32(1.0) / np.float32(f[r, arm, j] + 1)
                        f[r, arm, j] += 1
                        loc[r, arm, j] -= step
                    var[r, arm, j] -= step * step
                    scale[r, arm, j] = np.sqrt(var[r, arm, j])
            block_total += reward  # Rao-Blackwellised: the rate, not the 0/1 outcome
            if t == steps - 2:
                block_before_last[:] = block_total
            if t >= steps - window:
                block_tail += reward
        total[:, first : first + width] = block_total
        before_last[:, first : first + width] = block_before_last
        tail[:, first : first + width] = block_tail
    return total, before_last, tail
