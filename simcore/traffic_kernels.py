"""Compiled kernels of the batched traffic's step: car following and lane changes, one env at a time.

:func:`follow_and_change` does, for every env of the batch, what one step of
:class:`simcore.traffic.BatchedTraffic` needs from its pool of road users (the traffic slots,
the learned cars, with footprint lanes their second entries, and the phantom leader at the end
of the flat pool arrays): sort the env's road users by ``(lane, x)``, find each vehicle's
leader (the next road user of its lane) and each lane's last road user, the gaps, the lane
drops' standing walls, the IDM accelerations, and MOBIL's lane changes (at most one per env).
:func:`idm`, :func:`wall_ahead` and :func:`closed_at` are the scalar rules they share with the
arrivals and the episode start (:func:`idm_into`, :func:`walls_ahead_into`, :func:`closed_into`).
The model is documented in :mod:`simcore.traffic`.

Why compiled (numba) and not numpy: the same step written with numpy was about a hundred
passes over the ``[E, P]`` pool (1024 envs x 31 road users at medium traffic), each a few
tens of microseconds, so the traffic cost about six times the empty-road world's whole step
(docs/traffic.md, "Speed"). Here one pass over each env's few road users does it all, with no
Python loop over envs or vehicles. Each floating-point operation is the one the numpy code
did, in the same order (no ``fastmath``, so no reassociation or fused multiply-adds): the
recorded traffic trajectories replay bit for bit (``tests/test_behaviour_fixture.py``). The
sort starts from the env's order of the step before (``order``), so it is nearly sorted and
an insertion sort takes one pass; ties (only the empty slots, which lead no one) may come in
another order than numpy's ``argsort`` gave, which changes nothing.

Functions are compiled on first use and cached beside this file (``cache=True``; numba falls
back to its user cache directory where that is not writable).
"""

from __future__ import annotations

import numba
import numpy as np

PARAMS = ("accel", "decel", "emergency_decel", "time_headway", "min_gap", "inv_v0", "delta",
          "inv_two_sqrt_ab", "politeness", "threshold", "keep_right", "safe_decel")  # fmt: skip
"""The per-slot parameters, in the order of the provider's ``[len(PARAMS), E, M]`` table."""
(ACCEL, DECEL, EMERGENCY_DECEL, TIME_HEADWAY, MIN_GAP, INV_V0, DELTA, INV_TWO_SQRT_AB, POLITENESS, THRESHOLD,
 KEEP_RIGHT, SAFE_DECEL) = range(len(PARAMS))  # fmt: skip

NO_GAP = 1.0e9
"""Gap to an absent leader or follower (the IDM interaction term is then ~0)."""


@numba.njit(cache=True)
def idm(
    v: float, gap: float, dv: float, accel: float, inv_v0: float, delta: float, time_headway: float,
    min_gap: float, inv_two_sqrt_ab: float, emergency_decel: float, delta4: bool,
) -> float:  # fmt: skip
    """IDM acceleration at speed ``v``, bumper-to-bumper ``gap`` and approach rate ``dv = v -
    v_leader``, floored at ``-emergency_decel``; ``delta4``: the exponent is 4 (two squarings)."""
    ratio = v * inv_v0
    if delta4:
        ratio *= ratio
        ratio *= ratio
    else:
        ratio = ratio**delta
    desired = v * time_headway
    desired += v * dv * inv_two_sqrt_ab
    if desired < 0.0:
        desired = 0.0
    desired += min_gap
    desired /= gap if gap >= 1e-6 else 1e-6
    desired *= desired
    acc = 1.0 - ratio
    acc -= desired
    acc *= accel
    return acc if acc >= -emergency_decel else -emergency_decel


@numba.njit(cache=True)
def idm_into(
    out: np.ndarray, v: np.ndarray, gap: np.ndarray, dv: np.ndarray, accel: np.ndarray, inv_v0: np.ndarray,
    delta: np.ndarray, time_headway: np.ndarray, min_gap: np.ndarray, inv_two_sqrt_ab: np.ndarray,
    emergency_decel: np.ndarray, delta4: bool,
) -> None:  # fmt: skip
    """:func:`idm` of 1-d arrays (one vehicle per entry) into ``out``."""
    for i in range(out.shape[0]):
        out[i] = idm(v[i], gap[i], dv[i], accel[i], inv_v0[i], delta[i], time_headway[i], min_gap[i],
                     inv_two_sqrt_ab[i], emergency_decel[i], delta4)  # fmt: skip


@numba.njit(cache=True)
def wall_ahead(wall_from: np.ndarray, wall_to: np.ndarray, lane: int, front: float) -> float:
    """Where ``lane`` closes next ahead of a front at ``front``: the start of its first closed
    stretch not yet passed (inf: none; inside one, that stretch's start behind the front).
    ``wall_from, wall_to``: ``[lanes + 1, J]`` stretches, padded with ``(inf, -inf)``."""
    wall = np.inf
    for j in range(wall_from.shape[1]):
        if wall_to[lane, j] > front and wall_from[lane, j] < wall:
            wall = wall_from[lane, j]
    return wall


@numba.njit(cache=True)
def closed_at(wall_from: np.ndarray, wall_to: np.ndarray, lane: int, low: float, high: float) -> bool:
    """``lane`` is closed somewhere over ``[low, high]``."""
    for j in range(wall_from.shape[1]):  # noqa: SIM110 (numba compiles no generator inside any())
        if wall_from[lane, j] <= high and wall_to[lane, j] > low:
            return True
    return False


@numba.njit(cache=True)
def walls_ahead_into(
    out: np.ndarray, wall_from: np.ndarray, wall_to: np.ndarray, lane: np.ndarray, front: np.ndarray
) -> None:
    """:func:`wall_ahead` of 1-d arrays into ``out``."""
    for i in range(out.shape[0]):
        out[i] = wall_ahead(wall_from, wall_to, lane[i], front[i])


@numba.njit(cache=True)
def closed_into(
    out: np.ndarray, wall_from: np.ndarray, wall_to: np.ndarray, lane: np.ndarray, low: np.ndarray, high: np.ndarray
) -> None:
    """:func:`closed_at` of 1-d arrays into ``out``."""
    for i in range(out.shape[0]):
        out[i] = closed_at(wall_from, wall_to, lane[i], low[i], high[i])


@numba.njit(cache=True)
def _held(prm: np.ndarray, e: int, i: int, v: float, acc: float) -> float:
    """How much its leader holds slot ``i`` back: free-road minus actual acceleration."""
    ratio = v * prm[INV_V0, e, i]
    ratio *= ratio
    return prm[ACCEL, e, i] * (1.0 - ratio * ratio) - acc


@numba.njit(cache=True)
def _idm_of(prm: np.ndarray, e: int, i: int, v: float, gap: float, dv: float, delta4: bool) -> float:
    """:func:`idm` with the parameters of slot ``(e, i)``."""
    return idm(v, gap, dv, prm[ACCEL, e, i], prm[INV_V0, e, i], prm[DELTA, e, i], prm[TIME_HEADWAY, e, i],
               prm[MIN_GAP, e, i], prm[INV_TWO_SQRT_AB, e, i], prm[EMERGENCY_DECEL, e, i], delta4)  # fmt: skip


@numba.njit(cache=True)
def _search(key: np.ndarray, order: np.ndarray, e: int, value: float) -> int:
    """The first sorted position of env ``e`` whose key is ``>= value`` (``searchsorted``, left)."""
    lo, hi = 0, order.shape[1]
    while lo < hi:
        mid = (lo + hi) // 2
        if key[e, order[e, mid]] < value:
            lo = mid + 1
        else:
            hi = mid
    return lo


@numba.njit(cache=True)
def follow_and_change(
    px: np.ndarray, pv: np.ndarray, phl: np.ndarray, plane: np.ndarray, mask: np.ndarray, prm: np.ndarray,
    key: np.ndarray, order: np.ndarray, tail: np.ndarray, acc: np.ndarray, y: np.ndarray,
    x_below: np.ndarray, x_above: np.ndarray, wall_from: np.ndarray, wall_to: np.ndarray,
    lanes: int, width: float, key_offset: float, lane_width: float, delta4: bool, narrow: bool, curved: bool,
    change: bool, phase: np.ndarray, step_phase: int, strategic: bool, strategic_bias: float,
    strategic_lookahead: float,
) -> int:  # fmt: skip
    """One step's car following and lane changes of every env; returns the number of changes.

    Pool (``P`` road users per env, the ``M`` traffic slots first): ``px, pv, phl`` flat
    ``[E * P + 1]`` positions along their lane, speeds along x and half lengths, the last entry
    the phantom leader (far ahead, standing); ``plane [E, P]`` lanes (``lanes``: absent).
    Traffic slots: ``mask [E, M]`` present, ``prm [len(PARAMS), E, M]`` parameters.
    Written: ``acc [E, M]`` the IDM accelerations (the changers' in their new lane), ``tail
    [E, lanes + 1]`` each lane's last road user (flat pool index; the phantom when none), a
    changer's lane in ``plane`` and then its y (straight road: ``y [E, M]``, the lane centre)
    or its position along the new lane (curved: in ``px``). Scratch: ``key [E, P]``; ``order
    [E, P]`` each env's sort order (kept for the next step's warm start).
    Curved road: ``x_below, x_above [E, M]`` each slot's position in the lane below and above
    at its road s (unused on a straight road). Lane drops (``narrow``): ``wall_from,
    wall_to`` the closed stretches. MOBIL (``change``): slots with ``phase == step_phase``
    are candidates, and with ``strategic`` those whose lane ends within
    ``strategic_lookahead``; ``strategic_bias`` towards a lane that ends later.
    """
    e_count, p = plane.shape
    m = mask.shape[1]
    phantom = e_count * p
    gb = lanes + 1
    pos = np.empty(p, np.int64)
    leader = np.empty(m, np.int64)
    gap = np.empty(m)
    wall_gap = np.full(m, np.inf)
    wall_led = np.zeros(m, np.bool_)
    side_incentive, side_x, side_acc = np.empty(2), np.empty(2), np.empty(2)  # right, left
    changes = 0
    for e in range(e_count):
        base = e * p
        # ---- keys and the sort by (lane, x), warm-started from the last step's order
        for j in range(p):
            k = float(plane[e, j] + e * gb)
            k *= width
            k += px[base + j]
            k -= key_offset
            key[e, j] = k
        for a in range(1, p):
            o = order[e, a]
            ko = key[e, o]
            b = a - 1
            while b >= 0 and key[e, order[e, b]] > ko:
                order[e, b + 1] = order[e, b]
                b -= 1
            order[e, b + 1] = o
        # ---- leaders (the next road user of a present lane's run) and each lane's last road user
        for g in range(gb):
            tail[e, g] = phantom
        last_group = -1
        for q in range(p):
            j = order[e, q]
            g = plane[e, j]
            pos[j] = q
            if g != last_group:
                tail[e, g] = base + j
                last_group = g
            if j < m:
                lead = phantom
                if q + 1 < p and g < lanes:
                    nxt = order[e, q + 1]
                    if plane[e, nxt] == g:
                        lead = base + nxt
                leader[j] = lead
        # ---- gaps, walls, IDM of every slot
        for i in range(m):
            me = base + i
            li = leader[i]
            x, v, hl = px[me], pv[me], phl[me]
            g_ = px[li]
            g_ -= phl[li]
            g_ -= x
            g_ -= hl
            dv = v - pv[li]
            if narrow:
                front = x + hl
                wg = wall_ahead(wall_from, wall_to, plane[e, i], front) - front
                wall_gap[i] = wg
                wall_led[i] = wg < g_
                if wall_led[i]:
                    g_ = wg
                    dv = v
            gap[i] = g_
            acc[e, i] = _idm_of(prm, e, i, v, g_, dv, delta4)
        if not change:
            continue
        # ---- MOBIL: each candidate's best side, the env's largest incentive changes
        best_incentive = -np.inf
        chosen, chosen_lane, chosen_x, chosen_acc = -1, 0, 0.0, 0.0
        for i in range(m):
            if not mask[e, i]:
                continue
            leaving = strategic and wall_gap[i] < strategic_lookahead
            if phase[i] != step_phase and not leaving:
                continue
            me = base + i
            lane = plane[e, i]
            x, v, hl = px[me], pv[me], phl[me]
            acc_now = acc[e, i]
            q = pos[i]
            fo_traffic = False
            fi = i
            if q > 0:
                prev = order[e, q - 1]
                if plane[e, prev] == lane and prev < m:
                    fo_traffic = True
                    fi = prev
            # only vehicles held back (or holding their follower back) can gain more than the
            # threshold (a vehicle's acceleration is at most its free-road one); with a
            # keep-right bias, every vehicle off lane 0 is considered
            gain = _held(prm, e, i, v, acc_now) + prm[POLITENESS, e, i] * (
                _held(prm, e, fi, pv[base + fi], acc[e, fi]) if fo_traffic else 0.0
            )
            gain += prm[KEEP_RIGHT, e, i] * (1.0 if lane > 0 else 0.0)
            if not (gain > prm[THRESHOLD, e, i] or leaving):
                continue
            old_term = 0.0
            if fo_traffic:
                fo = base + fi
                gap_after = 2.0 * hl + gap[i] + (x - hl - px[fo] - phl[fo])
                f_speed = pv[fo]
                leader_speed = 0.0 if (narrow and wall_led[i]) else pv[leader[i]]
                old_term = _idm_of(prm, e, fi, f_speed, gap_after, f_speed - leader_speed, delta4) - acc[e, fi]
            side_incentive[0] = side_incentive[1] = -np.inf
            for side in range(2):  # right (lane - 1) first: a tie goes right
                d = 2 * side - 1
                target = lane + d
                if target < 0 or target >= lanes:
                    continue
                x2 = x
                if curved:
                    x2 = x_above[e, i] if d > 0 else x_below[e, i]
                base_key = float(e * gb + target) * width
                idx = _search(key, order, e, base_key + (x2 - key_offset))
                has_nl = idx < p and key[e, order[e, idx]] >= base_key and key[e, order[e, idx]] < base_key + width
                has_nf = (
                    idx > 0 and key[e, order[e, idx - 1]] >= base_key and key[e, order[e, idx - 1]] < base_key + width
                )
                nl = base + order[e, idx] if has_nl else phantom
                gap_front = px[nl] - phl[nl] - x2 - hl
                gap_back = NO_GAP
                nf = phantom
                if has_nf:
                    nf = base + order[e, idx - 1]
                    gap_back = x2 - hl - px[nf] - phl[nf]
                new_leader_speed = pv[nl]
                valid = True
                bias = 0.0
                if narrow:  # no change into the target lane's closed stretch; it leads when nearer
                    valid = not closed_at(wall_from, wall_to, target, x2 - hl, x2 + hl)
                    wg = wall_ahead(wall_from, wall_to, target, x2 + hl) - (x2 + hl)
                    if wg < gap_front:
                        gap_front = wg
                        new_leader_speed = 0.0
                    if strategic:
                        own = wall_gap[i]
                        near = (own if own <= wg else wg) < strategic_lookahead
                        if near and wg > own:
                            bias = strategic_bias
                        if near and wg < own:
                            valid = False
                acc_self = _idm_of(prm, e, i, v, gap_front, v - new_leader_speed, delta4)
                safe = valid and gap_front > 0.0 and gap_back > 0.0 and acc_self >= -prm[SAFE_DECEL, e, i]
                new_term = 0.0
                if has_nf:
                    nf_slot = nf - base
                    owner = nf_slot if nf_slot < m else i  # a learned follower: the changer's parameters
                    nf_speed = pv[nf]
                    acc_nf_after = _idm_of(prm, e, owner, nf_speed, gap_back, nf_speed - v, delta4)
                    safe = safe and acc_nf_after >= -prm[SAFE_DECEL, e, i]
                    if nf_slot < m:
                        gap_nf_now = px[nl] - phl[nl] - px[nf] - phl[nf]
                        acc_nf_now = _idm_of(prm, e, owner, nf_speed, gap_nf_now, nf_speed - pv[nl], delta4)
                        new_term = acc_nf_after - acc_nf_now
                incentive = acc_self - acc_now
                incentive += prm[POLITENESS, e, i] * (new_term + old_term)
                incentive -= prm[KEEP_RIGHT, e, i] * d + prm[THRESHOLD, e, i]
                if narrow and strategic:
                    incentive += bias
                if safe and incentive > 0.0:
                    side_incentive[side] = incentive
                    side_x[side] = x2
                    side_acc[side] = acc_self
            go = 1 if side_incentive[1] > side_incentive[0] else 0
            if side_incentive[go] > best_incentive:
                best_incentive = side_incentive[go]
                chosen, chosen_lane, chosen_x, chosen_acc = i, lane + 2 * go - 1, side_x[go], side_acc[go]
        if chosen < 0:
            continue
        me = base + chosen
        plane[e, chosen] = chosen_lane
        if curved:  # the world position is written after the integration
            px[me] = chosen_x
        else:
            y[e, chosen] = (chosen_lane + 0.5) * lane_width
        acc[e, chosen] = chosen_acc
        # a changer behind the target lane's last road user becomes its last (for the arrivals)
        last = tail[e, chosen_lane]
        rear = px[me] - phl[me]
        if last == phantom or rear < px[last] - phl[last]:
            tail[e, chosen_lane] = me
        changes += 1
    return changes
