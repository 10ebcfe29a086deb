"""The batched multi-agent env base: many copies of one scenario stepped as arrays.

``BatchedMultiAgentEnv(scenario, num_envs)`` keeps every quantity in preallocated arrays
shaped ``[num_envs, num_agents, ...]`` and steps them with numpy, with no Python loop over
environments or agents.

Step contract (``step(actions[E, N, 2])``):

* Actions must be finite and shaped ``[E, N, 2]`` (a ``ValueError`` names the problem).
  They are clipped to the action box ``[-1, 1]`` (documented, like Gymnasium's
  ``ClipAction``; ``info["clipped_actions"]`` counts clipped entries), then action noise
  ``U(-noise.action, noise.action)`` is added.
* Only *active* agents move. An agent stops being active when it reaches its goal or
  breaks (see :mod:`simcore.rules`); it is frozen and no longer an obstacle.
* Returns ``obs [E, N, D]``, ``rewards [E, N]``, ``terminated [E, N]`` (True on the step an
  agent reaches or breaks), ``truncated [E, N]`` (True for agents still active when the
  episode hits ``max_steps``) and ``info``, a dict of arrays. ``info["active"]`` says which
  agents were active at the start of the step; rows where it is False carry no
  transition (reward 0) and a trainer should mask them out.
* An episode ends when no agent is active or ``max_steps`` is reached.
  ``info["done"][e]`` is True on that step.

Autoreset rule (same-step, as Gymnasium's ``AutoresetMode.SAME_STEP``): with
``autoreset=True`` an env whose episode ended is reset inside the same ``step`` call; the
returned ``obs`` row is the first observation of the new episode and the last observation
of the old one is in ``info["final_obs"]``. The episode summary (``success``,
``episode_length``, ``episode_return``, ``reach_step``, ``broken_course``, ``broken_agent``,
``reached``) is valid in the rows where ``info["done"]`` is True. With ``autoreset=False``
(the PettingZoo and Gymnasium views) a finished env stays finished until ``reset``: it
reports ``done`` once, on the step its episode ends, and its step counter stops.

Returned arrays are views of internal buffers that the next call overwrites: copy what
you keep.

Random draws come from one ``numpy.random.Generator`` per env batch, in a fixed order
(the parity contract between hosts): at reset, the scenario's start sampling then the
observation noise; at each step, action noise ``[E, N, 2]``, then observation noise for
every env, then (autoreset) start sampling for the finished envs and their observation
noise.

Solo mode (``solo=True``) is the curriculum's first stage: every agent is alone in its
own copy of the world, so there are no agent-agent collisions and the others part of
every observation is zero.

Other road users (``entities=``, an :class:`~simcore.entities.EntityProvider`): each env
has ``provider.capacity`` entity slots (``self.entities``, an
:class:`~simcore.entities.EntityBatch`), which the provider fills at every episode start
(after the starts are drawn) and every step (after the agents moved). The world then
tests every moving agent against every entity (collision kind ``"traffic"``: the agent
breaks with ``-collision_penalty``, as for the course; precedence course, traffic, other
agent), and, when ``provider.observed``, lets each agent observe its K nearest road users
among the other agents and the entities (:mod:`simcore.observation`; K may then be up to
``N - 1 + capacity``). The provider's random draws are its own, so the world's draw order
above is the same with or without entities. Without a provider (or with capacity 0)
nothing of this runs; in solo mode the provider is not used (stage 1 is the empty road).
The episode summary then also holds ``broken_traffic``. Without ``entities=`` the world
takes the scenario's own (:meth:`~simcore.scenario.Scenario.make_entities`, e.g. the lane
change's background traffic; none by default; both at once is a ``ValueError``); a ``seed``
given here also seeds the
provider (:meth:`~simcore.entities.EntityProvider.seed`), as ``reset(seed=...)`` does.

Visibility (``scenario.observation_radius``, None by default): others farther than the
radius from an agent (true centre distance) are absent from its others part, exactly as
an inactive agent's slot is (zeros, present = 0).

Agents absent from an episode (a scenario with ``variable_agents``, e.g. a
:class:`simcore.mixture.MixtureScenario` of a 2-, a 3- and a 4-car task in one batch of
4-agent slots): :meth:`Scenario.sample_episodes` says per episode which slots hold an agent
(``self.present [E, N]``). An absent agent is inactive from the first step (no transition,
never moved, never an obstacle, never observed), its episode counts as a success when
every *present* agent reached its goal, and the episode summary gains ``present``. With
every agent present (every other scenario) nothing of this changes a bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from simcore.entities import EntityBatch, EntityProvider, NoEntities
from simcore.geometry import (
    ShapeConfig,
    boxes_overlap,
    circles_overlap,
    entity_hits,
    outside_arc_course,
    outside_bounds,
    overlaps_rectangles,
    overlaps_sectors,
)
from simcore.kinematics import HEADING, STATE_DIM, X, Y, advance
from simcore.observation import (
    AGENT_SLOTS,
    ObservationLayout,
    ObservationScratch,
    assemble_observations,
    draw_observation_noise,
    noise_shapes,
    uniform_into,
    write_observations,
)
from simcore.rules import step_rewards
from simcore.scenario import Scenario

ACTION_DIM = 2
COLLISION_KINDS = ("course", "traffic", "agent")
"""What an agent can break on, in precedence order: the course, another road user, another agent."""
FEW_ENVS = 16
"""Up to this many envs the step takes the paths with fewer numpy calls (the one-env hosts);
above it, the ones that are cheaper per element (training batches). Both give the same bits."""


def check_seed(seed: Any) -> None:
    """Raise ``ValueError`` unless ``seed`` is None or an integer >= 0 (``True`` is not a seed)."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")


class BatchedMultiAgentEnv:
    """``num_envs`` copies of ``scenario`` stepped together (see module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        num_envs: int = 1,
        *,
        solo: bool = False,
        seed: int | None = None,
        autoreset: bool = True,
        agent_indices: Sequence[int] | None = None,
        entities: EntityProvider | None = None,
    ) -> None:
        if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        all_agents = scenario.num_agents
        indices = tuple(range(all_agents)) if agent_indices is None else tuple(agent_indices)
        if not indices or len(set(indices)) != len(indices) or not all(0 <= i < all_agents for i in indices):
            raise ValueError(
                f"agent_indices must be distinct indices in [0, {all_agents - 1}], got {agent_indices!r}"
            )
        self.scenario = scenario
        self.num_envs = num_envs
        self.solo = solo
        self.autoreset = autoreset
        self.agent_indices = indices
        self.agent_names = tuple(scenario.agent_names[i] for i in indices)
        self.num_agents = n = len(indices)
        if scenario.agent_slots not in AGENT_SLOTS:
            raise ValueError(f"agent_slots must be one of {list(AGENT_SLOTS)}, got {scenario.agent_slots!r}")
        if entities is not None and not isinstance(entities, EntityProvider):
            raise TypeError(f"entities must be an EntityProvider, got {type(entities).__name__}")
        own = scenario.make_entities()  # the scenario's own road users (e.g. traffic), if any
        # a solo world has no road users, but keeps the layout of the world it trains for (K
        # slots): it holds just enough always-empty entity slots to fill the K - (N - 1) slots
        # that the other agents cannot (the same observations as with the traffic's capacity,
        # since nothing is visible in a solo world, at a fraction of the cost)
        layout_slots = 0
        if solo and own is not None and own.observed:
            wanted = n - 1 if scenario.num_observed_others is None else scenario.num_observed_others
            layout_slots = min(own.capacity, max(0, wanted - (n - 1)))
        own = None if solo else own
        if own is not None and entities is not None:
            raise ValueError(
                f"scenario {scenario.name!r} brings its own road users ({type(own).__name__}, e.g. from traffic=...) "
                f"and the host passes entities={type(entities).__name__}; use one of the two"
            )
        entities = own if entities is None else entities
        self.provider: EntityProvider = NoEntities(layout_slots) if entities is None or solo else entities
        m = self.provider.capacity
        EntityBatch(0, m)  # checks the capacity (an integer >= 0) with a named error
        self.observe_entities = bool(m > 0 and self.provider.observed)
        max_k = n - 1 + (m if self.observe_entities else 0)
        k = n - 1 if scenario.num_observed_others is None else scenario.num_observed_others
        if not 0 <= k <= max_k:
            seen = f"{n} agents and {m} observed entity slots" if self.observe_entities else f"{n} agents"
            raise ValueError(f"num_observed_others must be in [0, {max_k}] for {seen}, got {k}")
        if scenario.agent_slots == "fixed" and k < n - 1:
            raise ValueError(f"num_observed_others must be at least {n - 1} (N - 1) with agent_slots='fixed', got {k}")
        self.agent_slots = scenario.agent_slots
        self.layout = ObservationLayout(k)
        self._fixed_slots = k == n - 1 and not self.observe_entities  # each other agent has its slot
        self.rng = np.random.default_rng(seed)
        if seed is not None:
            self.provider.seed(seed)
        self.radius = scenario.observation_radius
        e = num_envs
        work = self._work = _StepWork(e, n, self.layout, m, scenario.shape)
        self.entities = work.entities_ext.rows(slice(0, e))
        # state, goals and obs are the first E rows of buffers with room for E restarted
        # envs, so a step observes the continuing and the restarted envs in one pass
        self.state = work.state_ext[:e]
        self.goals = work.goals_ext[:e]
        self.obs = work.obs_ext[:e]
        self.active = np.zeros((e, n), dtype=bool)
        self.present = np.ones((e, n), dtype=bool)  # which agent slots hold an agent this episode
        self.variable_agents = scenario.variable_agents
        self.reached = np.zeros((e, n), dtype=bool)
        self.broken_course = np.zeros((e, n), dtype=bool)
        self.broken_agent = np.zeros((e, n), dtype=bool)
        self.broken_traffic = np.zeros((e, n), dtype=bool)
        self.steps = np.zeros(e, dtype=np.int64)
        self.episode_return = np.zeros((e, n))
        self.reach_step = np.full((e, n), -1, dtype=np.int64)
        self._final_obs = np.zeros_like(self.obs)
        self._summary = {
            "success": np.zeros(e, dtype=bool),
            "episode_length": np.zeros(e, dtype=np.int64),
            "episode_return": np.zeros((e, n)),
            "reach_step": np.full((e, n), -1, dtype=np.int64),
            "reached": np.zeros((e, n), dtype=bool),
            "broken_course": np.zeros((e, n), dtype=bool),
            "broken_agent": np.zeros((e, n), dtype=bool),
        }
        if m > 0:
            self._summary["broken_traffic"] = np.zeros((e, n), dtype=bool)
        if self.variable_agents:
            self._summary["present"] = np.ones((e, n), dtype=bool)

    # ------------------------------------------------------------------ helpers
    def _visible(self, rows: np.ndarray | None = None) -> np.ndarray:
        """``[E, N, N]`` (or ``[len(rows), N, N]``) which agents each agent observes: the
        active others, none in solo mode. The full-batch result is an internal buffer; in
        the fixed-slot layout (K = N - 1, no observed entities) its diagonal is left as it
        is, because that layout never reads it (one pass fewer per step)."""
        off_diagonal = self._work.off_diagonal
        if rows is not None:
            active = self.active[rows]
            if self.solo:
                return np.zeros((len(rows), self.num_agents, self.num_agents), dtype=bool)
            return active[:, None, :] & active[:, :, None] & off_diagonal
        work = self._work
        vis = work.visible_ext[: self.num_envs]
        if self.solo:
            vis[...] = False
        elif self.num_envs <= FEW_ENVS:  # few envs: broadcasting costs fewer numpy calls (same result)
            np.logical_and(self.active[:, None, :], self.active[:, :, None], out=vis)
            vis &= off_diagonal
        else:  # on the flattened [E, N * N] view: gathers beat broadcasting over short axes
            flat = vis.reshape(self.num_envs, -1)
            np.logical_and(self.active[:, work.observer_of_flat], self.active[:, work.observed_of_flat], out=flat)
            if not self._fixed_slots:
                flat &= work.off_diagonal_flat
        return vis

    def _observe(self) -> None:
        """Observe every env (one draw of observation noise for all of them)."""
        noise = self.scenario.noise
        visible, pool = self._visible(), None
        if self.observe_entities:
            visible, pool = self._pool(visible)
        write_observations(
            self.obs, self.state, self.goals, visible, self.layout,
            noise.own_observation, noise.others_observation, self.rng, scratch=self._work.scratch, pool=pool,
            radius=self.radius, agent_slots=self.agent_slots,
        )  # fmt: skip

    def _pool(self, agent_visible: np.ndarray, restarted: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The observable road users ``[E + R, N + M, 5]`` (agents, then entity slots) of
        the E envs and of the ``restarted`` envs waiting after them in the work rows, and
        who sees whom ``[E + R, N, N + M]``: the agents as in ``agent_visible``, an entity
        when its slot is filled and the observer is active (every agent of a new episode)."""
        work, n, e = self._work, self.num_agents, self.num_envs
        pool = work.pool_ext[: e + restarted]
        visible = work.pool_visible_ext[: e + restarted]
        pool[:e, :n] = self.state
        pool[:e, n:] = self.entities.state
        visible[:, :, :n] = agent_visible
        np.logical_and(self.active[:, :, None], self.entities.mask[:, None, :], out=visible[:e, :, n:])
        if restarted:
            new = work.entities_ext.rows(slice(e, e + restarted))
            pool[e:, :n] = work.state_ext[e : e + restarted]
            pool[e:, n:] = new.state
            visible[e:, :, n:] = new.mask[:, None, :]
            if self.variable_agents:  # an absent agent sees nobody
                visible[e:, :, n:] &= work.present_ext[e : e + restarted, :, None]
        return visible, pool

    def _observe_and_restart(self, rows: np.ndarray) -> None:
        """Observe every env and restart the finished ``rows``, in the documented draw order
        (observation noise for every env, start sampling, the restarted envs' observation
        noise) but with one assembly pass over the E + R rows."""
        work, e, r = self._work, self.num_envs, len(rows)
        noise = self.scenario.noise
        # state and goals are normally views of the first E rows; after a deep copy, pickling
        # or a rebinding they may not be, and then they are copied in (and obs copied out)
        for array, ext in ((self.state, work.state_ext), (self.goals, work.goals_ext)):
            if array.base is not ext:
                ext[:e] = array
        own_shape, others_shape = noise_shapes((e + r, *self.state.shape[1:]), self.layout)
        own = work.scratch.get("own_noise", own_shape)
        others = work.scratch.get("others_noise", others_shape)
        draw_observation_noise(self.rng, noise.own_observation, noise.others_observation, own[:e], others[:e])
        visible = work.visible_ext[: e + r]
        self._visible()  # rows [:e]
        self._sample_starts(work.state_ext[e : e + r], work.goals_ext[e : e + r], work.present_ext[e : e + r])
        visible[e:] = False if self.solo else work.off_diagonal
        if self.variable_agents and not self.solo:  # nobody sees or is seen by an absent agent
            new_present = work.present_ext[e : e + r]
            visible[e:] &= new_present[:, None, :]
            visible[e:] &= new_present[:, :, None]
        pool = None
        if self.provider.capacity:
            restarted = work.entities_ext.rows(slice(e, e + r))
            restarted.clear()
            self.provider.reset(work.state_ext[e : e + r], work.goals_ext[e : e + r], rows, restarted)
            restarted.check()
            if self.observe_entities:
                visible, pool = self._pool(visible, r)
        draw_observation_noise(self.rng, noise.own_observation, noise.others_observation, own[e:], others[e:])
        assemble_observations(
            work.obs_ext[: e + r], work.state_ext[: e + r], work.goals_ext[: e + r], visible, self.layout,
            own, others, scratch=work.scratch, pool=pool, radius=self.radius, agent_slots=self.agent_slots,
        )  # fmt: skip
        if self.obs.base is not work.obs_ext:
            self.obs[...] = work.obs_ext[:e]

    def _sample_starts(self, state_out: np.ndarray, goals_out: np.ndarray, present_out: np.ndarray) -> None:
        state, goals, present = self.scenario.sample_episodes(self.rng, len(state_out), self.solo)
        if self.num_agents == self.scenario.num_agents:  # every agent, in order
            state_out[...] = state
            goals_out[...] = goals
        else:
            cols = list(self.agent_indices)
            state_out[...] = state[:, cols]
            goals_out[...] = goals[:, cols]
            present = None if present is None else present[:, cols]
        if present is not None:  # otherwise every slot is present, as the arrays start (and stay)
            present_out[...] = present

    def _agent_collisions(self, moving: np.ndarray) -> np.ndarray:
        """``[E, N]`` agents overlapping another moving agent (each pair tested once)."""
        work = self._work
        i, j = work.pair_i, work.pair_j
        state = self.state
        xi, yi = state[:, i, X], state[:, i, Y]
        xj, yj = state[:, j, X], state[:, j, Y]
        shape = self.scenario.shape
        if shape.kind == "circle":
            pair = circles_overlap(xi, yi, xj, yj, 2.0 * shape.radius)
        else:
            # the box test only for pairs whose circumscribed circles touch (an exact
            # prefilter: boxes can only overlap then), elementwise, so the same bits
            hl, hw = 0.5 * shape.length, 0.5 * shape.width
            dx, dy = xi - xj, yi - yj
            near = dx * dx + dy * dy <= work.box_reach_squared
            if not near.any():
                return work.no_hits
            pair = np.zeros(near.shape, dtype=bool)
            rows, cols = np.nonzero(near)
            pi, pj = i[cols], j[cols]
            pair[rows, cols] = boxes_overlap(
                xi[rows, cols], yi[rows, cols], state[rows, pi, HEADING],
                xj[rows, cols], yj[rows, cols], state[rows, pj, HEADING], hl, hw, hl, hw,
            )  # fmt: skip
        pair &= moving[:, i]
        pair &= moving[:, j]
        hit: np.ndarray = (pair @ work.pair_members) > 0.0
        return hit

    def _clear_episodes(self, rows: np.ndarray) -> None:
        """Episode bookkeeping of a fresh start in ``rows`` (states, goals and presence already set)."""
        self.active[rows] = self.present[rows] if self.variable_agents else True
        self.reached[rows] = False
        self.broken_course[rows] = False
        self.broken_agent[rows] = False
        if self.provider.capacity:  # never set without entities
            self.broken_traffic[rows] = False
        self.steps[rows] = 0
        self.episode_return[rows] = 0.0
        self.reach_step[rows] = -1

    def get_state(self) -> dict[str, Any]:
        """Copies of every episode array, the episode summary and the generator state:
        enough for :meth:`set_state` to continue this env exactly (checkpoints)."""
        state: dict[str, Any] = {
            "arrays": {k: v.copy() for k, v in vars(self).items() if isinstance(v, np.ndarray)},
            "summary": {k: v.copy() for k, v in self._summary.items()},
            "rng": self.rng.bit_generator.state,
        }
        if self.provider.capacity:
            state["entities"] = self.entities.copy_state()
            provider_state = getattr(self.provider, "get_state", None)  # a provider with state of its own
            if provider_state is not None:
                state["provider"] = provider_state()
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (arrays must match this env's shapes)."""
        for key, value in state["arrays"].items():
            value = np.asarray(value)
            current = getattr(self, key)
            if current.shape != value.shape:
                raise ValueError(f"saved env array {key!r} has shape {value.shape}, env has {current.shape}")
            current[...] = value
        for key, value in state["summary"].items():
            self._summary[key][...] = np.asarray(value)
        self.rng.bit_generator.state = state["rng"]
        if "entities" in state:
            self.entities.load_state(state["entities"])
        if "provider" in state:
            self.provider.set_state(state["provider"])  # type: ignore[attr-defined]

    def broken_by_kind(self) -> dict[str, np.ndarray]:
        """``{kind: [E, N]}``: which agents broke on each of :data:`COLLISION_KINDS` this episode."""
        return {"course": self.broken_course, "traffic": self.broken_traffic, "agent": self.broken_agent}

    def broken(self) -> np.ndarray:
        """``[E, N]`` agents that broke this episode, on anything."""
        return self.broken_course | self.broken_traffic | self.broken_agent

    def distance_to_goal(self) -> np.ndarray:
        """``[E, N]`` Euclidean distance of every agent's centre to its goal."""
        return np.hypot(self.goals[..., 0] - self.state[..., X], self.goals[..., 1] - self.state[..., Y])

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a new episode in every env; ``seed`` (an integer >= 0) re-seeds the generator."""
        check_seed(seed)
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.provider.seed(seed)
        self._sample_starts(self.state, self.goals, self.present)
        rows = np.arange(self.num_envs)
        self._clear_episodes(rows)
        if self.provider.capacity:
            self.entities.clear()
            self.provider.reset(self.state, self.goals, rows, self.entities)
            self.entities.check()
        self._observe()
        return self.obs, {"active": self.active.copy()}

    def check_actions(self, actions: Any) -> np.ndarray:
        """Validate an action batch; returns it as a float array (not yet clipped)."""
        arr = np.asarray(actions, dtype=np.float64)
        expected = (self.num_envs, self.num_agents, ACTION_DIM)
        if arr.shape != expected:
            raise ValueError(f"actions must have shape {expected} (num_envs, num_agents, 2), got {arr.shape}")
        if not np.isfinite(arr).all():
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise ValueError(f"actions must be finite; got {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}")
        return arr

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Advance every env by one step (see the module docstring for the contract)."""
        arr = self.check_actions(actions)
        work = self._work
        clipped = np.clip(arr, -1.0, 1.0, out=work.clipped)
        num_clipped = int(np.count_nonzero(clipped != arr))
        scenario = self.scenario
        moving = work.moving
        np.copyto(moving, self.active)
        controls = uniform_into(self.rng, scenario.noise.action, work.controls)
        controls += clipped
        advance(self.state, controls, scenario.kinematics, moving)
        running = (moving @ work.ones) > 0.0  # envs still in an episode (always all, with autoreset)
        self.steps += running
        entities = self.entities
        if self.provider.capacity:
            self.provider.step(self.state, moving, entities)
            entities.check()

        x, y, heading = self.state[..., X], self.state[..., Y], self.state[..., HEADING]
        if scenario.course_arc is None:
            hit_course = outside_bounds(x, y, heading, scenario.shape, scenario.bounds)
        else:
            hit_course = outside_arc_course(x, y, heading, scenario.shape, scenario.course_arc)
        if scenario.off_road:
            hit_course |= overlaps_rectangles(x, y, heading, scenario.shape, scenario.off_road)
        if scenario.off_road_arcs:
            hit_course |= overlaps_sectors(x, y, heading, scenario.shape, scenario.off_road_arcs)
        hit_agent = work.no_hits if self.solo or self.num_agents == 1 else self._agent_collisions(moving)
        hit_env = hit_course
        if self.provider.capacity:
            hit_traffic = entity_hits(
                self.state, moving, scenario.shape, entities.state, entities.half_length, entities.half_width,
                entities.mask,
            )  # fmt: skip
            hit_traffic &= ~hit_course
            hit_env = hit_course | hit_traffic
        rewards, reached, broke = step_rewards(
            self.distance_to_goal(), hit_env, hit_agent, moving, scenario.reward, clipped
        )
        terminated = reached | broke
        # with few envs, steps where nothing terminates skip the no-op updates below (with
        # many, something terminates on nearly every step, and the check would only cost)
        if self.num_envs > FEW_ENVS or terminated.any():
            self.reached |= reached
            broke_env = broke & hit_env
            if self.provider.capacity:
                self.broken_course |= broke_env & hit_course
                self.broken_traffic |= broke_env & hit_traffic
            else:
                self.broken_course |= broke_env
            self.broken_agent |= broke ^ broke_env
            self.active &= ~terminated
            np.copyto(self.reach_step, self.steps[:, None], where=reached)
        self.episode_return += rewards
        timeout = self.steps >= scenario.max_steps
        truncated = self.active & timeout[:, None]
        done = (self.active @ work.ones) == 0.0
        done |= timeout
        done &= running  # without autoreset, a finished env reports done once, not on every later step

        rows = np.flatnonzero(done) if self.num_envs > FEW_ENVS or done.any() else work.no_rows
        if self.autoreset and len(rows):
            self._observe_and_restart(rows)
        else:
            self._observe()
        info: dict[str, Any] = {"active": moving, "done": done, "clipped_actions": num_clipped}
        if len(rows):
            self._final_obs[rows] = self.obs[rows]
            summary = self._summary
            if self.variable_agents:  # every present agent reached its goal
                summary["success"][rows] = (self.reached[rows] | ~self.present[rows]).all(axis=1)
                summary["present"][rows] = self.present[rows]
            else:
                summary["success"][rows] = self.reached[rows].all(axis=1)
            summary["episode_length"][rows] = self.steps[rows]
            summary["episode_return"][rows] = self.episode_return[rows]
            summary["reach_step"][rows] = self.reach_step[rows]
            summary["reached"][rows] = self.reached[rows]
            summary["broken_course"][rows] = self.broken_course[rows]
            summary["broken_agent"][rows] = self.broken_agent[rows]
            if self.provider.capacity:
                summary["broken_traffic"][rows] = self.broken_traffic[rows]
            if self.autoreset:  # the restarted envs' states and first observations sit after row E
                e = self.num_envs
                self.state[rows] = work.state_ext[e : e + len(rows)]
                self.goals[rows] = work.goals_ext[e : e + len(rows)]
                self.obs[rows] = work.obs_ext[e : e + len(rows)]
                if self.variable_agents:
                    self.present[rows] = work.present_ext[e : e + len(rows)]
                if self.provider.capacity:
                    entities.assign_rows(rows, work.entities_ext.rows(slice(e, e + len(rows))))
                self._clear_episodes(rows)
            else:
                self.active[rows] = False
        info["final_obs"] = self._final_obs
        info.update(self._summary)
        return self.obs, rewards, terminated, truncated, info

    @property
    def finished(self) -> np.ndarray:
        """``[E]`` True where the episode is over and (without autoreset) awaits ``reset``."""
        finished: np.ndarray = (self.active @ self._work.ones) == 0.0
        return finished


class _StepWork:
    """Work arrays and constants of :class:`BatchedMultiAgentEnv` (kept off the env itself,
    whose own ndarray attributes are exactly its state, e.g. for checkpoints)."""

    def __init__(self, e: int, n: int, layout: ObservationLayout, m: int, shape: ShapeConfig) -> None:
        self.state_ext = np.zeros((2 * e, n, STATE_DIM))
        self.goals_ext = np.zeros((2 * e, n, 2))
        self.present_ext = np.ones((2 * e, n), dtype=bool)
        self.obs_ext = np.zeros((2 * e, n, layout.size))
        self.visible_ext = np.zeros((2 * e, n, n), dtype=bool)
        self.scratch = ObservationScratch(capacity=2 * e)
        self.clipped = np.zeros((e, n, ACTION_DIM))
        self.controls = np.zeros((e, n, ACTION_DIM))
        self.moving = np.zeros((e, n), dtype=bool)
        self.no_hits = np.zeros((e, n), dtype=bool)
        self.no_rows = np.zeros(0, dtype=np.int64)
        # box footprints: (2 x half diagonal)^2, the centre distance within which two can overlap
        self.box_reach_squared = shape.length * shape.length + shape.width * shape.width
        # other road users: E rows of entity slots plus E for restarted envs, and the pool
        # of observable road users (agents, then entities) with who sees whom
        self.entities_ext = EntityBatch(2 * e, m)
        self.pool_ext = np.zeros((2 * e, n + m, STATE_DIM)) if m else np.zeros((0, n, STATE_DIM))
        self.pool_visible_ext = np.zeros((2 * e, n, n + m), dtype=bool) if m else np.zeros((0, n, n), dtype=bool)
        self.off_diagonal = ~np.eye(n, dtype=bool)
        self.off_diagonal_flat = self.off_diagonal.ravel()
        self.observer_of_flat = np.repeat(np.arange(n), n)  # row i of the flattened [N, N]
        self.observed_of_flat = np.tile(np.arange(n), n)  # column j
        # each unordered pair (i < j) once, and which agents each pair holds ([P, N] incidence)
        self.pair_i, self.pair_j = np.triu_indices(n, 1)
        pairs = np.arange(len(self.pair_i))
        self.pair_members = np.zeros((len(pairs), n))
        self.pair_members[pairs, self.pair_i] = self.pair_members[pairs, self.pair_j] = 1.0
        # numpy reductions over a short last axis (any(axis=-1) over N agents) are ~5x
        # slower than a small matrix product, so "any agent" is a product with ones
        self.ones = np.ones(n)
