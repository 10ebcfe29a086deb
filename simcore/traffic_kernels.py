"""Compiled kernels of the batched traffic: the step, the arrivals and an episode's start, env by env.

:func:`follow_and_change` does, for every env of the batch, what one step of
:class:`simcore.traffic.BatchedTraffic` needs from its pool of road users (the traffic slots,
the learned cars, with footprint lanes their second entries, and the phantom leader at the end
of the flat pool arrays): sort the env's road users by ``(lane, x)``, find each vehicle's
leader (the next road user of its lane) and each lane's last road user, the gaps, the lane
drops' standing walls, the IDM accelerations, MOBIL's lane changes (at most one per env),
the Euler update and the exits. :func:`arrivals_into` inserts the due arrivals that have
room, :func:`place_start_into` an episode's starting vehicles, :func:`set_vehicles_into` the
parameters of vehicles the provider places itself (all three through one per-vehicle rule).
:func:`idm`, :func:`wall_ahead` and :func:`closed_at` are the scalar rules they share
(:func:`closed_into` applies the last to arrays). The random draws stay with the provider
(numpy), in their order. The model is documented in :mod:`simcore.traffic`.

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

import math

import numba
import numpy as np

from simcore.geometry import box_overlaps
from simcore.kinematics import HEADING, V, W, X, Y
from simcore.road_frame import lane_length_at, lane_point_at, road_length_at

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
    key: np.ndarray, order: np.ndarray, tail: np.ndarray, acc: np.ndarray, world: np.ndarray,
    lane_scale: np.ndarray, lane_radius: np.ndarray, lane_arc_end: np.ndarray, arc_length: float,
    inv_curvature: float, wall_from: np.ndarray, wall_to: np.ndarray, lane_end: np.ndarray,
    lanes: int, width: float, key_offset: float, lane_width: float, dt: float, delta4: bool, narrow: bool,
    curved: bool, change: bool, phase: np.ndarray, step_phase: int, strategic: bool, strategic_bias: float,
    strategic_lookahead: float, pos: np.ndarray, leader: np.ndarray, gap: np.ndarray, wall_gap: np.ndarray,
    wall_led: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """One step of every env's traffic but the arrivals: car following, lane changes, the Euler
    update (SUMO's default: ``v' = max(0, v + acc dt)``, ``x' = x + v' dt``) and the exits
    (a present vehicle whose rear passed its lane's end ``lane_end[lane]`` leaves: its slot is
    freed in ``mask`` and ``plane``). Returns the numbers of lane changes and of exits.

    Pool (``P`` road users per env, the ``M`` traffic slots first): ``px, pv, phl`` flat
    ``[E * P + 1]`` positions along their lane, speeds along x and half lengths, the last entry
    the phantom leader (far ahead, standing); ``plane [E, P]`` lanes (``lanes``: absent).
    Traffic slots: ``mask [E, M]`` present, ``prm [len(PARAMS), E, M]`` parameters.
    Written: the slots' new positions and speeds in ``px, pv``; ``tail [E, lanes + 1]`` each
    lane's last road user before the update (flat pool index; the phantom when none), a
    changer's lane in ``plane`` and, on a curved road, its position along the new lane; the
    entity batch's ``world [E, M, 5]`` speeds and x (on a straight road, and a changer's y:
    the lane centre) or the whole world pose (on a curved road). Scratch (preallocated by
    the caller: fresh arrays of this size every step cost page faults): ``acc [E, M]``, ``key
    [E, P]``, each pool member's sorted position ``pos [E, P]``, each slot's ``leader``, ``gap``,
    lane-drop ``wall_gap`` and whether that wall leads, ``wall_led`` (``[E, M]``); ``order
    [E, P]`` each env's sort order (kept for the next step's warm start).
    Curved road (``curved``): the road frame's per-lane tables (:meth:`simcore.road_frame.RoadFrame.lane_tables`:
    ``lane_scale``, ``lane_radius``, ``lane_arc_end``), its ``arc_length`` and ``1 / curvature``
    (unused on a straight road). Lane drops (``narrow``): ``wall_from,
    wall_to`` the closed stretches. MOBIL (``change``): slots with ``phase == step_phase``
    are candidates, and with ``strategic`` those whose lane ends within
    ``strategic_lookahead``; ``strategic_bias`` towards a lane that ends later.
    """
    e_count, p = plane.shape
    m = mask.shape[1]
    phantom = e_count * p
    gb = lanes + 1
    changes = exits = 0
    for e in range(e_count):
        base = e * p
        # ---- keys and the sort by (lane, x), warm-started from the last step's order
        for j in range(p):
            k = float(plane[e, j] + e * gb)
            k *= width
            if plane[e, j] < lanes:  # an absent member (an empty slot, a car not moving) sorts last, wherever it is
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
            pos[e, j] = q
            if g != last_group:
                tail[e, g] = base + j
                last_group = g
            if j < m:
                lead = phantom
                if q + 1 < p and g < lanes:
                    nxt = order[e, q + 1]
                    if plane[e, nxt] == g:
                        lead = base + nxt
                leader[e, j] = lead
        # ---- gaps, walls, IDM of every present slot (an empty one's values are never read: it
        # sorts after every lane, so it leads and follows no one, and is rewritten when reused)
        for i in range(m):
            if not mask[e, i]:
                continue
            me = base + i
            li = leader[e, i]
            x, v, hl = px[me], pv[me], phl[me]
            g_ = px[li]
            g_ -= phl[li]
            g_ -= x
            g_ -= hl
            dv = v - pv[li]
            if narrow:
                front = x + hl
                wg = wall_ahead(wall_from, wall_to, plane[e, i], front) - front
                wall_gap[e, i] = wg
                wall_led[e, i] = wg < g_
                if wall_led[e, i]:
                    g_ = wg
                    dv = v
            gap[e, i] = g_
            acc[e, i] = _idm_of(prm, e, i, v, g_, dv, delta4)
    if change:
        changes = _change_lanes(
            px, pv, phl, plane, mask, prm, key, order, tail, acc, world, lane_scale, arc_length, wall_from, wall_to,
            lanes, width, key_offset, lane_width, delta4, narrow, curved, phase, step_phase, strategic, strategic_bias,
            strategic_lookahead, pos, leader, gap, wall_gap, wall_led,
        )  # fmt: skip
    # ---- the Euler update and the exits
    for e in range(e_count):
        base = e * p
        for i in range(m):
            if not mask[e, i]:
                continue
            me = base + i
            a = acc[e, i] * dt
            v = pv[me] + a
            if v < 0.0:
                v = 0.0
            pv[me] = v
            px[me] += v * dt
            world[e, i, V] = v
            lane = plane[e, i]
            if px[me] - phl[me] > lane_end[lane]:
                mask[e, i] = False
                plane[e, i] = lanes
                exits += 1
            elif curved:
                world[e, i, X], world[e, i, Y], world[e, i, HEADING] = lane_point_at(
                    lane_radius[lane], lane_arc_end[lane], px[me], inv_curvature
                )
            else:
                world[e, i, X] = px[me]
    return changes, exits


@numba.njit(cache=True)
def _change_lanes(
    px: np.ndarray, pv: np.ndarray, phl: np.ndarray, plane: np.ndarray, mask: np.ndarray, prm: np.ndarray,
    key: np.ndarray, order: np.ndarray, tail: np.ndarray, acc: np.ndarray, world: np.ndarray, lane_scale: np.ndarray,
    arc_length: float, wall_from: np.ndarray, wall_to: np.ndarray, lanes: int, width: float, key_offset: float,
    lane_width: float, delta4: bool, narrow: bool, curved: bool, phase: np.ndarray, step_phase: int,
    strategic: bool, strategic_bias: float, strategic_lookahead: float, pos: np.ndarray, leader: np.ndarray,
    gap: np.ndarray, wall_gap: np.ndarray, wall_led: np.ndarray,
) -> int:  # fmt: skip
    """MOBIL in every env (:func:`follow_and_change`, with its scratch: each slot's sorted
    position ``pos``, ``leader``, ``gap``, lane-drop ``wall_gap`` and whether the wall leads,
    ``wall_led``, all ``[E, ...]``): each candidate's best side, then the env's largest
    incentive changes. Returns the number of changes. (One call for all envs: a call per env
    would pass every array again, with its reference counting, each time.)"""
    e_count, p = plane.shape
    m = mask.shape[1]
    phantom = e_count * p
    gb = lanes + 1
    side_incentive, side_x, side_acc = np.empty(2), np.empty(2), np.empty(2)  # right, left
    changes = 0
    for e in range(e_count):
        base = e * p
        # ---- MOBIL: each candidate's best side, the env's largest incentive changes
        best_incentive = -np.inf
        chosen, chosen_lane, chosen_x, chosen_acc = -1, 0, 0.0, 0.0
        for i in range(m):
            if not mask[e, i]:
                continue
            leaving = strategic and wall_gap[e, i] < strategic_lookahead
            if phase[i] != step_phase and not leaving:
                continue
            me = base + i
            lane = plane[e, i]
            x, v, hl = px[me], pv[me], phl[me]
            acc_now = acc[e, i]
            q = pos[e, i]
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
                gap_after = 2.0 * hl + gap[e, i] + (x - hl - px[fo] - phl[fo])
                f_speed = pv[fo]
                leader_speed = 0.0 if (narrow and wall_led[e, i]) else pv[leader[e, i]]
                old_term = _idm_of(prm, e, fi, f_speed, gap_after, f_speed - leader_speed, delta4) - acc[e, fi]
            side_incentive[0] = side_incentive[1] = -np.inf
            for side in range(2):  # right (lane - 1) first: a tie goes right
                d = 2 * side - 1
                target = lane + d
                if target < 0 or target >= lanes:
                    continue
                x2 = x
                if curved:  # the same road s (the same angle on the arc) in the target lane
                    x2 = lane_length_at(lane_scale[target], road_length_at(lane_scale[lane], x, arc_length), arc_length)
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
                        own = wall_gap[e, i]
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
        if curved:  # its position along the new lane (the world pose follows in the update)
            px[me] = chosen_x
        else:
            world[e, chosen, Y] = (chosen_lane + 0.5) * lane_width
        acc[e, chosen] = chosen_acc
        # a changer behind the target lane's last road user becomes its last (for the arrivals)
        last = tail[e, chosen_lane]
        rear = px[me] - phl[me]
        if last == phantom or rear < px[last] - phl[last]:
            tail[e, chosen_lane] = me
        changes += 1
    return changes


@numba.njit(cache=True)
def set_vehicles_into(
    prm: np.ndarray, v0_out: np.ndarray, desired: np.ndarray, env: np.ndarray, slot: np.ndarray, kind: np.ndarray,
    factor: np.ndarray, type_params: np.ndarray, max_speed: np.ndarray, speed_limit: float,
) -> None:  # fmt: skip
    """Store the parameters of new vehicles of types ``kind`` with speed factors ``factor`` at
    slots ``(env, slot)`` (1-d arrays): their rows of ``type_params [len(PARAMS), types]``, the
    desired speed ``min(max_speed, speed_limit * factor)`` into ``v0_out [E, M]`` and
    ``desired`` (one per vehicle), and its inverse as ``inv_v0``."""
    for q in range(env.shape[0]):
        desired[q] = _set_vehicle(prm, v0_out, env[q], slot[q], kind[q], factor[q], type_params, max_speed,
                                  speed_limit)  # fmt: skip


@numba.njit(cache=True)
def _desired_speed(max_speed: float, speed_limit: float, factor: float) -> float:
    """A vehicle's desired speed: ``min(max_speed, speed_limit * factor)``."""
    v0 = speed_limit * factor
    return max_speed if max_speed <= v0 else v0


@numba.njit(cache=True)
def _set_vehicle(
    prm: np.ndarray, v0_out: np.ndarray, e: int, s: int, k: int, factor: float, type_params: np.ndarray,
    max_speed: np.ndarray, speed_limit: float,
) -> float:  # fmt: skip
    """:func:`set_vehicles_into` for one vehicle; returns its desired speed."""
    v0 = _desired_speed(max_speed[k], speed_limit, factor)
    v0_out[e, s] = v0
    for r in range(type_params.shape[0]):
        prm[r, e, s] = 1.0 / v0 if r == INV_V0 else type_params[r, k]
    return v0


@numba.njit(cache=True)
def arrivals_into(
    next_arrival: np.ndarray, pending_type: np.ndarray, pending_factor: np.ndarray, tail: np.ndarray,
    px: np.ndarray, pv: np.ndarray, phl: np.ndarray, plane: np.ndarray, mask: np.ndarray, prm: np.ndarray,
    v0_out: np.ndarray, world: np.ndarray, half_length: np.ndarray, half_width: np.ndarray,
    type_params: np.ndarray, length: np.ndarray, width: np.ndarray, max_speed: np.ndarray, lane_start: np.ndarray,
    speed_limit: float, lane_width: float, dt: float, max_depart_delay: float, delta4: bool, curved: bool,
    lane_radius: np.ndarray, lane_arc_end: np.ndarray, inv_curvature: float, done: np.ndarray, counts: np.ndarray,
) -> int:  # fmt: skip
    """Advance every arrival clock ``next_arrival [E, lanes]`` by ``dt`` and insert the due
    arrivals that have room (:mod:`simcore.traffic`: the IDM of the pending vehicle, at its
    desired speed with its rear at the lane's start, brakes no harder than its ``decel``
    behind the lane's last road user ``tail``); the rank-th inserting lane of an env takes the
    env's rank-th free slot (in slot order). An arrival waiting longer than
    ``max_depart_delay`` is dropped. Writes the new vehicles into the pool, the parameters and
    the entity batch (``world``: x, y, v, w, heading; on a curved road (``curved``) the pose of
    the lane point from the frame's ``lane_radius``, ``lane_arc_end`` and ``1 / curvature``, as
    :func:`follow_and_change` does), and each done arrival's ``(env, lane)`` into ``done``
    (inserted or dropped: it needs a new pending vehicle and clock). ``counts``: entered,
    dropped blocked, dropped with no slot (added to). Returns the number of done arrivals."""
    e_count, lanes = next_arrival.shape
    p = plane.shape[1]
    m = mask.shape[1]
    n_done = 0
    for e in range(e_count):
        free = 0  # the next slot to look at for a free one
        for lane in range(lanes):
            next_arrival[e, lane] -= dt
            if not next_arrival[e, lane] <= 0.0:
                continue
            k = pending_type[e, lane]
            v0 = _desired_speed(max_speed[k], speed_limit, pending_factor[e, lane])
            last = tail[e, lane]
            last_rear = px[last] - phl[last]  # the phantom: far ahead
            start = lane_start[lane]
            gap = last_rear - (start + length[k])
            acc = idm(v0, gap, v0 - pv[last], type_params[ACCEL, k], 1.0 / v0, type_params[DELTA, k],
                      type_params[TIME_HEADWAY, k], type_params[MIN_GAP, k], type_params[INV_TWO_SQRT_AB, k],
                      type_params[EMERGENCY_DECEL, k], delta4)  # fmt: skip
            room = acc >= -type_params[DECEL, k]
            slot = -1
            if room:
                while free < m and mask[e, free]:
                    free += 1
                if free < m:
                    slot = free
                    free += 1
            if slot >= 0:
                _set_vehicle(prm, v0_out, e, slot, k, pending_factor[e, lane], type_params, max_speed, speed_limit)
                me = e * p + slot
                plane[e, slot] = lane
                centre = start + 0.5 * length[k]
                px[me] = centre
                pv[me] = v0
                phl[me] = 0.5 * length[k]
                if curved:
                    world[e, slot, X], world[e, slot, Y], world[e, slot, HEADING] = lane_point_at(
                        lane_radius[lane], lane_arc_end[lane], centre, inv_curvature
                    )
                else:
                    world[e, slot, X] = centre
                    world[e, slot, Y] = (lane + 0.5) * lane_width
                    world[e, slot, HEADING] = 0.0
                world[e, slot, V] = v0
                world[e, slot, W] = 0.0
                half_length[e, slot] = 0.5 * length[k]
                half_width[e, slot] = 0.5 * width[k]
                mask[e, slot] = True
                counts[0] += 1
            elif next_arrival[e, lane] < -max_depart_delay:
                counts[2 if room else 1] += 1
            else:
                continue
            done[n_done, 0], done[n_done, 1] = e, lane
            n_done += 1
    return n_done


@numba.njit(cache=True)
def place_start_into(
    plane: np.ndarray, px: np.ndarray, pv: np.ndarray, phl: np.ndarray, prm: np.ndarray, v0_out: np.ndarray,
    world: np.ndarray, half_length: np.ndarray, half_width: np.ndarray, mask: np.ndarray, rows: np.ndarray,
    lane_of: np.ndarray, x: np.ndarray, rear: np.ndarray, world_x: np.ndarray, world_y: np.ndarray,
    world_heading: np.ndarray, kind: np.ndarray, factor: np.ndarray, starts: np.ndarray, type_params: np.ndarray,
    length: np.ndarray, width: np.ndarray, max_speed: np.ndarray, speed_limit: float, lanes: int,
    behind: float, clear_half_length: float, clear_half_width: float, narrow: bool, wall_from: np.ndarray,
    wall_to: np.ndarray,
) -> None:  # fmt: skip
    """Put an episode's starting vehicles into the first ``count`` slots of the envs ``rows``
    (:meth:`simcore.traffic.BatchedTraffic.reset`): vehicle ``s`` of row ``q`` at lane position
    ``x[q, s]`` (rear ``rear``) in lane ``lane_of[s]``, world pose ``world_x, world_y,
    world_heading``, type ``kind`` and speed factor ``factor``. A vehicle inside a learned
    car's start clearance (``starts [R, N, 5]``: a box of half sizes ``clear_half_length,
    clear_half_width`` centred ``behind / 2`` behind the car) or, on a lane drop, on a closed
    stretch is left out (its slot empty); before a lane drop one starts no faster than it can
    stop at its lane's end braking at its ``decel``. ``world``, ``half_length``,
    ``half_width``, ``mask``: the ``R`` rows of the entity batch being filled."""
    r, count = x.shape
    p = plane.shape[1]
    n = starts.shape[1]
    for q in range(r):
        env = rows[q]
        for s in range(count):
            k = kind[q, s]
            hl, hw = 0.5 * length[k], 0.5 * width[k]
            hit = False
            for i in range(n):
                h = starts[q, i, HEADING]
                cx = starts[q, i, X] - 0.5 * behind * math.cos(h)
                cy = starts[q, i, Y] - 0.5 * behind * math.sin(h)
                if box_overlaps(cx, cy, h, world_x[q, s], world_y[q, s], world_heading[q, s], clear_half_length,
                                clear_half_width, hl, hw):  # fmt: skip
                    hit = True
                    break
            lane = lane_of[s]
            if narrow and closed_at(wall_from, wall_to, lane, rear[q, s], rear[q, s] + length[k]):
                hit = True
            v0 = _set_vehicle(prm, v0_out, env, s, k, factor[q, s], type_params, max_speed, speed_limit)
            if narrow:  # before a lane drop, no faster than it can stop at the lane's end braking at b
                front = rear[q, s] + length[k]
                room = wall_ahead(wall_from, wall_to, lane, front) - front
                room -= type_params[MIN_GAP, k]
                stop = math.sqrt(2.0 * type_params[DECEL, k] * (room if room >= 0.0 else 0.0))
                if stop < v0:
                    v0 = stop
            me = env * p + s
            plane[env, s] = lanes if hit else lane
            px[me] = x[q, s]
            pv[me] = v0
            phl[me] = hl
            world[q, s, X] = world_x[q, s]
            world[q, s, Y] = world_y[q, s]
            world[q, s, V] = v0
            world[q, s, W] = 0.0
            world[q, s, HEADING] = world_heading[q, s]
            half_length[q, s] = hl
            half_width[q, s] = hw
            mask[q, s] = not hit
