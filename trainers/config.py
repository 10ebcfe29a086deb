"""The training config (one frozen dataclass), its TOML sections, and how files and ``--set`` overrides build it.

Every knob of a run is a field of :class:`TrainConfig`, validated by
:func:`simcore.config.from_dict` (unknown keys and out-of-range values are errors that
name the field and its section). Sources are deep-merged in order - defaults, a TOML file,
``key=value`` overrides (dotted keys reach into tables, e.g. ``env_config.max_steps=300``)
- and then validated once; the run folder keeps the resolved config as ``config.toml``.

In TOML the fields sit in sections (:func:`config_to_toml` writes them so)::

    algo = "iatrpo"       # top level: the run's identity, algo and seed
    seed = 0
    [env]                 # name (the field env), config (the field env_config: the env's own overrides)
    [schedule]            # batch and iteration counts: num_envs, rollout_steps, iterations,
                          #   stage1_iterations, stage2_iterations, stage1_dir, stage2_init,
                          #   stage2_partners, stage2_partner_share, stage2_partner_noise, stage2_partner_reward,
                          #   stage2_action_gain_spread,
                          #   stage2_teacher (+ _rounds, _epochs, _fit, _envs, _steps, _levels, _hurry_x, _late_slope),
                          #   traffic_curriculum, ...
    [trpo]                # the learning step: max_kl, stage2_max_kl, cg_*, fvp_subsample, backtracks,
                          #   gamma, lam, entropy_coef, normalize_advantages, vf_*
    [model]               # the networks: hidden, init_log_std, stage2_min_log_std, normalize_obs,
                          #   squash_mean, obs_clip, normalize_present_only, ma_module, set_hidden,
                          #   set_heads, set_pool, share_agents, agent_frames, frame_centre,
                          #   exploration_correlation
    [runtime]             # what may change when a run resumes: threads, critic_thread,
                          #   checkpoint_every, tensorboard

Every source may also be flat (the form of the committed run folders and of ``--set``):
``max_kl = 0.02`` and ``[trpo] max_kl = 0.02`` (``--set trpo.max_kl=0.02``) are the same
field, and so are ``env = "R2"`` / ``env.name = "R2"`` and ``env_config.max_steps`` /
``env.config.max_steps``. Each field's section is in its metadata (:data:`SECTIONS` lists them).

TRPO defaults are OpenAI baselines' MuJoCo ones (max_kl 0.01, cg_iters 10, cg_damping
0.1, gamma 0.99, lam 0.98, vf_iters 5, vf_stepsize 1e-3 with Adam); batch size
(``num_envs * rollout_steps`` env steps per iteration) and iteration counts are tuned
per env in ``trainers/configs/``.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from simcore.config import ConfigError, bounded, choice, deep_merge, from_dict, to_dict, tomllib
from simcore.registry import ENVIRONMENTS, make_scenario
from trainers.algorithms import ALGORITHMS
from trainers.frames import check_frames
from trainers.model_spec import MA_MODULES, SET_POOLS

TEACHERS = ("gap-acceptance",)  # schedule.stage2_teacher (trainers/imitation.py); "" for none
TEACHER_FITS = ("all-rows", "one-round")  # schedule.stage2_teacher_fit (trainers/imitation.py)
TEACHER_SETTINGS = tuple(f"stage2_teacher_{name}" for name in (
    "rounds", "epochs", "fit", "envs", "steps", "hurry_x", "late_slope", "levels"))
"""The schedule fields that only mean something with ``stage2_teacher`` set."""
PARTNER_REWARDS = ("own", "team", "partner-gains")  # schedule.stage2_partner_reward (the learner in a partner env)
TOP = ""  # the section of the top-level keys (algo, seed)
SECTION_ORDER = (TOP, "env", "schedule", "trpo", "model", "runtime")  # as config_to_toml writes them


def _default(spec: dataclasses.Field[Any]) -> Any:
    """A dataclass field's default value (its factory's product for a mutable one)."""
    if spec.default_factory is not dataclasses.MISSING:
        return spec.default_factory()
    return spec.default


def _in(section: str, spec: Any, key: str | None = None) -> Any:
    """``spec`` (a dataclass field) placed in TOML section ``section``, written there as ``key`` (default: its name)."""
    meta = {**spec.metadata, "section": section}
    if key is not None:
        meta["key"] = key
    return field(default=spec.default, default_factory=spec.default_factory, metadata=meta)


@dataclass(frozen=True)
class TrainConfig:
    """One training run: env, algorithm, schedule, TRPO and model hyper-parameters (sections: module docstring)."""

    env: str = _in("env", choice("C2-fixed", tuple(ENVIRONMENTS), doc="environment name"), key="name")
    algo: str = _in(TOP, choice("iatrpo", ALGORITHMS, doc="matrpo, iatrpo (curriculum) or independent"))
    seed: int = _in(TOP, bounded(0, 0, None, doc="seed of the env generator and torch"))
    env_config: dict[str, Any] = _in(  # noqa: RUF009 (_in returns a field with a default_factory)
        "env", field(default_factory=dict, metadata={"doc": "overrides of the env's config"}), key="config")
    num_envs: int = _in("schedule", bounded(64, 1, None, doc="parallel envs in the batched env"))
    rollout_steps: int = _in("schedule", bounded(128, 1, None, doc="env steps per env per iteration"))
    iterations: int = _in("schedule", bounded(100, 0, None, doc="matrpo / independent: TRPO iterations"))
    stage1_iterations: int = _in("schedule", bounded(60, 0, None, doc="iatrpo: stage-1 (solo, SA) iterations"))
    stage2_iterations: int = _in("schedule", bounded(60, 0, None, doc="iatrpo: stage-2 (MA) iterations"))
    stage1_dir: str = _in(
        "schedule", field(default="", metadata={"doc": "iatrpo: load stage 1 from this folder (skip it)"}))
    stage2_init: str = _in("schedule", field(default="", metadata={
        "doc": "iatrpo: start stage 2 from this finished IATRPO run's final model (and take its stage 1), "
               "e.g. to continue an empty-road stage 2 in traffic; the observation layout must match"}))
    stage2_partners: tuple[str, ...] = _in("schedule", field(default=(), metadata={
        "doc": "iatrpo: finished run folders of the same env (population A) whose frozen final policies play "
               "the other slot(s) of a share of the stage-2 envs, one partner drawn per episode "
               "(trainers/partners.py, docs/cross-play.md); empty: self-play only, the paper's stage 2"}))
    stage2_partner_share: float = _in("schedule", bounded(
        0.5, 0.0, 1.0, doc="iatrpo with stage2_partners: fraction of the stage-2 envs (rounded to whole envs) "
                           "whose other slot(s) a partner plays; the rest is self-play"))
    stage2_partner_noise: float = _in("schedule", bounded(
        0.0, 0.0, 2.0, doc="iatrpo with stage2_partners: the partners act with their mean plus this times their "
                           "own policy's std of Gaussian noise (0: deterministic, as in the evaluation; 1: their "
                           "trained policy's sampling), a wider population of behaviours"))
    stage2_action_gain_spread: float = _in("schedule", bounded(
        0.0, 0.0, 1.0, hi_open=True,
        doc="iatrpo: in stage 2 every agent's command is scaled by gains drawn per episode, agent and control "
            "from U(1 - s, 1 + s) (trainers/action_gains.py): each car, the learner's own copies included, "
            "drives a little differently in every episode; 0: none, the paper's stage 2. Never in evaluation"))
    stage2_partner_reward: str = _in("schedule", choice("own", PARTNER_REWARDS, doc=(
        "iatrpo with stage2_partners: the learner's reward in a partner env; own: its own (the paper's "
        "per-agent reward, as in self-play); team: its own plus the partners' rewards of that step, so a "
        "partner it pushes off the road or blocks costs it too; partner-gains: its own plus the partners' "
        "positive rewards only (with the paper's reward: +goal when a partner arrives; their penalties are "
        "not passed on). Self-play envs keep their own rewards")))
    stage2_teacher: str = _in("schedule", choice("", ("", *TEACHERS), doc=(
        "iatrpo: before stage 2's TRPO, fit the MA module to this scripted, privileged teacher by DAgger "
        "(trainers/imitation.py; gap-acceptance: lanechange/gap_acceptance.py, straight lane-change roads) "
        "over the run's traffic levels; empty: none, the paper's stage 2")))
    stage2_teacher_rounds: int = _in("schedule", bounded(
        4, 0, 100, doc="iatrpo with stage2_teacher: DAgger rounds after the teacher's own"))
    stage2_teacher_epochs: int = _in("schedule", bounded(
        6, 1, 1000, doc="iatrpo with stage2_teacher: epochs of the MA actor's fit after each round"))
    stage2_teacher_fit: str = _in("schedule", choice("all-rows", TEACHER_FITS, doc=(
        "iatrpo with stage2_teacher: what an epoch of the fit after each round is; all-rows: one pass over "
        "all rows so far (the fit grows with the rounds); one-round: as many rows as one round adds, drawn "
        "without replacement from all rows so far (every round's fit costs the same)")))
    stage2_teacher_envs: int = _in("schedule", bounded(
        256, 1, None, doc="iatrpo with stage2_teacher: batched envs per traffic level and round"))
    stage2_teacher_steps: int = _in("schedule", bounded(
        400, 1, None, doc="iatrpo with stage2_teacher: steps per traffic level and round"))
    stage2_teacher_hurry_x: float = _in("schedule", bounded(
        8.0, 0.0, None, doc="iatrpo with stage2_teacher gap-acceptance: x past which the driver slows a car not yet in "
                            "its goal lane to half speed (at or past the road's length: never)"))
    stage2_teacher_late_slope: float = _in("schedule", bounded(
        0.0, 0.0, None, doc="iatrpo with stage2_teacher gap-acceptance: lateral distance to the goal per unit of x "
                            "left past which the driver runs late, chaining its lane changes and steering up to "
                            "1 rad (lanechange/gap_acceptance.py); 0: never"))
    stage2_teacher_levels: tuple[str, ...] = _in("schedule", field(default=(), metadata={
        "doc": "iatrpo with stage2_teacher: the traffic levels the DAgger rounds drive, each in every round; "
               "empty: the curriculum's levels, then the run's own"}))
    traffic_curriculum: tuple[str, ...] = _in("schedule", field(default=(), metadata={
        "doc": "traffic levels to train through, in order, before the run's own env.config.traffic level "
               "(those from that level on are skipped): each a phase that continues the model of the one "
               "before (for iatrpo, of stage 2), in run_dir/curriculum/<k>-<level>/; empty: none"}))
    curriculum_iterations: tuple[int, ...] = _in("schedule", bounded(
        (), 1, None, doc="iterations of each traffic_curriculum level (one per level)"))
    max_kl: float = _in("trpo", bounded(0.01, 0.0, None, lo_open=True, doc="trust region: mean KL per update"))
    stage2_max_kl: float = _in("trpo", bounded(0.0, 0.0, None, doc="iatrpo stage 2 max_kl (0: same as max_kl)"))
    stage2_min_log_std: float = _in("model", bounded(
        -5.0, -5.0, 2.0,
        doc="iatrpo: stage 2 starts its log-std at max(SA log-std, this), per action dimension, so "
            "the MA module explores even when stage 1 has shrunk the noise (the default -5, the lowest "
            "init_log_std, leaves every SA log-std >= -5 as it is)",
    ))
    exploration_correlation: float = _in("model", bounded(
        0.0, 0.0, 1.0, hi_open=True,
        doc="correlation of the exploration noise between consecutive steps of an episode: AR(1) noise "
            "n_t = rho n_(t-1) + sqrt(1 - rho^2) e_t, fresh at each episode start, so every step's noise is "
            "still N(0, 1) (the per-step log-probability TRPO uses is its marginal, as in gSDE); 0: "
            "independent per step (the paper's); 0.9 keeps a sampled brake or swerve for about 1 s at 10 Hz. "
            "Applies to every phase the run trains (not to a stage 1 taken from stage1_dir)"))
    cg_iters: int = _in("trpo", bounded(10, 1, None, doc="conjugate-gradient iterations"))
    cg_damping: float = _in("trpo", bounded(0.1, 0.0, None, doc="Fisher damping"))
    fvp_subsample: int = _in("trpo", bounded(5, 1, None, doc="Fisher-vector products on every k-th sample"))
    backtracks: int = _in("trpo", bounded(10, 1, None, doc="line-search halvings"))
    gamma: float = _in("trpo", bounded(0.99, 0.0, 1.0, doc="discount"))
    lam: float = _in("trpo", bounded(0.98, 0.0, 1.0, doc="GAE lambda"))
    entropy_coef: float = _in("trpo", bounded(0.0, 0.0, None, doc="entropy bonus in the surrogate"))
    normalize_advantages: bool = _in(
        "trpo", field(default=True, metadata={"doc": "standardise advantages per agent"}))
    vf_iters: int = _in("trpo", bounded(5, 0, None, doc="critic epochs per iteration"))
    vf_stepsize: float = _in("trpo", bounded(1e-3, 0.0, None, lo_open=True, doc="critic Adam learning rate"))
    vf_minibatches: int = _in("trpo", bounded(8, 1, None, doc="critic minibatches per epoch"))
    hidden: tuple[int, ...] = _in("model", bounded((128, 128), 1, None, doc="hidden layer sizes of actor and critic"))
    init_log_std: float = _in("model", bounded(0.0, -5.0, 2.0, doc="initial log-std of the Gaussian policy"))
    normalize_obs: bool = _in("model", field(default=True, metadata={"doc": "running observation normalisation"}))
    squash_mean: bool = _in(
        "model", field(default=True, metadata={"doc": "tanh on the action mean (keeps it in the box)"}))
    obs_clip: float = _in("model", bounded(10.0, 0.0, None, lo_open=True, doc="clip of normalised inputs"))
    normalize_present_only: bool = _in("model", field(default=False, metadata={
        "doc": "normalise each others slot's columns over the rows where the slot holds a road user "
               "(not over empty, all-zero slots)"}))
    ma_module: str = _in("model", choice("mlp", MA_MODULES, doc=(
        "the multi-agent module (models that read the others): mlp (the paper's, fixed number of others), "
        "deepsets or attention (permutation invariant over the present others; docs/set-module.md)")))
    set_hidden: int = _in("model", bounded(64, 1, 4096, doc="set module: width of the per-other encoder (two "
                                                            "ReLU layers) and of the pooled vector"))
    set_heads: int = _in("model", bounded(4, 1, 64, doc="attention: heads (set_hidden must be a multiple)"))
    set_pool: str = _in("model", choice("max", SET_POOLS, doc="deepsets: pooling over the present others"))
    share_agents: bool = _in("model", field(default=False, metadata={
        "doc": "one set of weights (normaliser, log-std) for every agent, trained on all agents' samples; with a "
               "set module the model runs for any number of agents and others (ActorCritic.for_agents)"}))
    agent_frames: tuple[str, ...] = _in("model", field(default=(), metadata={
        "doc": "one frame per agent (identity, mirror-y, mirror-x, rotate-180) in which that agent reads its "
               "observation and acts; with share_agents and frames that map the agents' tasks onto each other the "
               "agents cannot tell their slots apart (trainers/frames.py, docs/cross-play.md); empty: none"}))
    frame_centre: tuple[float, ...] = _in("model", field(default=(0.0, 0.0), metadata={
        "doc": "the agent frames' line or point of symmetry (x, y): mirror-y about y = frame_centre[1], mirror-x "
               "about x = frame_centre[0], rotate-180 about the point"}))
    threads: int = _in("runtime", bounded(1, 1, 64, doc="torch intra-op threads"))
    critic_thread: bool = _in("runtime", field(
        default=True,
        metadata={"doc": "fit the critic on a second thread during the actor step and the next rollout "
                         "(same results, about 1.6x faster with a second core free)"},
    ))
    checkpoint_every: int = _in("runtime", bounded(5, 1, None, doc="iterations between checkpoints"))
    tensorboard: bool = _in(
        "runtime", field(default=True, metadata={"doc": "write TensorBoard events if available"}))

    def __post_init__(self) -> None:
        if not isinstance(self.env_config, Mapping):
            raise ConfigError(f"config field 'TrainConfig.env_config' must be a table, got {self.env_config!r}")
        if not isinstance(self.stage1_dir, str):
            raise ConfigError(f"config field 'TrainConfig.stage1_dir' must be a string, got {self.stage1_dir!r}")
        if not isinstance(self.stage2_init, str):
            raise ConfigError(f"config field 'TrainConfig.stage2_init' must be a string, got {self.stage2_init!r}")
        if not all(isinstance(p, str) and p for p in self.stage2_partners):
            raise ConfigError("config field 'TrainConfig.stage2_partners' must be a list of run folders (non-empty "
                              f"strings), got {list(self.stage2_partners)!r}")
        if len(set(self.stage2_partners)) != len(self.stage2_partners):
            raise ConfigError(f"config field 'TrainConfig.stage2_partners' names a run twice: "
                              f"{list(self.stage2_partners)!r}")
        if self.stage2_init and self.stage1_dir:
            raise ConfigError("config fields 'TrainConfig.stage2_init' and 'stage1_dir' exclude each other "
                              f"(stage2_init brings its own stage 1); got stage1_dir = {self.stage1_dir!r}")
        try:  # the env's own checks, now: a bad env config must fail before a run folder is made
            scenario = make_scenario(self.env, **self.env_config)
        except ConfigError as error:
            raise ConfigError(f"env.config (the {self.env} env's config): {error}") from None
        self._check_frames(len(scenario.agent_names))
        self._check_curriculum()
        if self.ma_module == "attention" and self.set_hidden % self.set_heads:
            raise ConfigError(f"config field 'model.set_hidden' = {self.set_hidden} must be a multiple of "
                              f"'model.set_heads' = {self.set_heads} (each attention head gets set_hidden / set_heads "
                              "columns)")
        if self.stage2_partner_noise and not self.stage2_partners:
            raise ConfigError(f"config field 'schedule.stage2_partner_noise' = {self.stage2_partner_noise} needs "
                              "'schedule.stage2_partners' (it is the partners' action noise)")
        if self.stage2_partner_reward != "own" and not self.stage2_partners:
            raise ConfigError(f"config field 'schedule.stage2_partner_reward' = {self.stage2_partner_reward!r} needs "
                              "'schedule.stage2_partners' (it is the learner's reward in a partner env)")
        if self.stage2_teacher:
            self._check_teacher()
        else:
            for name in TEACHER_SETTINGS:
                if getattr(self, name) != _default(self.__dataclass_fields__[name]):
                    raise ConfigError(f"config field 'schedule.{name}' = {getattr(self, name)!r} needs "
                                      "'schedule.stage2_teacher' (it is a setting of the teacher's DAgger or "
                                      "driver)")

    def _check_frames(self, num_agents: int) -> None:
        try:
            check_frames(self.agent_frames, num_agents, f"config field 'model.agent_frames' ({self.env})")
        except ValueError as error:
            raise ConfigError(str(error)) from None
        if len(self.frame_centre) != 2 or not all(math.isfinite(float(c)) for c in self.frame_centre):
            raise ConfigError(f"config field 'model.frame_centre' = {list(self.frame_centre)} must be two finite "
                              "numbers (x, y)")

    def _check_teacher(self) -> None:  # (the algorithm's own check: trainers.algorithms, its phases)
        from lanechange.gap_acceptance import GapAcceptanceDriver

        self._check_levels("schedule.stage2_teacher_levels", self.stage2_teacher_levels)
        try:
            GapAcceptanceDriver.road_of(make_scenario(self.env, **self.env_config))
        except ValueError as error:
            raise ConfigError(f"config field 'schedule.stage2_teacher' = {self.stage2_teacher!r}: {error}") from None

    def _check_levels(self, field_name: str, levels: Sequence[str]) -> None:
        """Each of ``levels`` is a traffic level of this env's scenario file (a named error for ``field_name``)."""
        for level in levels:
            try:
                make_scenario(self.env, **{**self.env_config, "traffic": level})
            except ConfigError as error:
                raise ConfigError(f"config field '{field_name}' level {level!r}: {error}") from None

    @property
    def teacher_levels(self) -> tuple[str | None, ...]:
        """The traffic levels stage2_teacher drives: ``stage2_teacher_levels``, or the curriculum's then the
        run's own (None: the file's)."""
        if self.stage2_teacher_levels:
            return tuple(self.stage2_teacher_levels)
        own = self.env_config.get("traffic")
        return tuple(dict.fromkeys([*(level for level, _ in self.curriculum), own]))

    def _check_curriculum(self) -> None:
        levels, counts = self.traffic_curriculum, self.curriculum_iterations
        if not all(isinstance(level, str) and level for level in levels):
            raise ConfigError(f"config field 'TrainConfig.traffic_curriculum' must be a list of traffic levels, "
                              f"got {list(levels)!r}")
        if len(counts) != len(levels):
            raise ConfigError(f"config field 'TrainConfig.curriculum_iterations' = {list(counts)} must give one "
                              f"iteration count per traffic_curriculum level ({len(levels)}: {list(levels)})")
        self._check_levels("TrainConfig.traffic_curriculum", levels)

    @property
    def curriculum(self) -> tuple[tuple[str, int], ...]:
        """The (level, iterations) trained before the run's own level: ``traffic_curriculum``
        up to the first occurrence of ``env_config["traffic"]``."""
        pairs = tuple(zip(self.traffic_curriculum, self.curriculum_iterations, strict=True))
        target = self.env_config.get("traffic")
        for k, (level, _) in enumerate(pairs):
            if level == target:
                return pairs[:k]
        return pairs

    @property
    def stage_max_kl(self) -> tuple[float, float]:
        return self.max_kl, (self.stage2_max_kl or self.max_kl)


def _sections() -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {section: {} for section in SECTION_ORDER}
    for f in dataclasses.fields(TrainConfig):
        out[f.metadata["section"]][f.metadata.get("key", f.name)] = f.name
    return out


SECTIONS: dict[str, dict[str, str]] = _sections()
"""Section (``""``: the top level) -> {key in that section: :class:`TrainConfig` field}, in TOML order."""
_QUALIFIED = {name: f"{section}.{key}" if section else key for section, keys in SECTIONS.items()
              for key, name in keys.items()}
RUNTIME_FIELDS: tuple[str, ...] = tuple(SECTIONS["runtime"].values())
"""The fields a resumed run may change (the ``[runtime]`` section)."""


def qualified_name(name: str) -> str:
    """Where field ``name`` sits in a sectioned TOML file (``max_kl`` -> ``trpo.max_kl``, ``env`` -> ``env.name``)."""
    return _QUALIFIED[name]


def flatten(source: Mapping[str, Any]) -> dict[str, Any]:
    """A flat ``{field: value}`` of a flat, sectioned or mixed mapping; unknown keys are errors.

    A field given both flat and in its section is an error, except a table (``env_config``),
    whose two parts are merged.

    A section's table is recognised by its name (``env`` is the section when it holds a
    table, the env name when it holds a string)."""
    out: dict[str, Any] = {}
    unknown: list[str] = []
    for key, value in source.items():
        keys = SECTIONS.get(key) if key != TOP else None
        if keys is not None and isinstance(value, Mapping):
            pairs = [(f"{key}.{sub}", keys.get(sub), v) for sub, v in value.items()]
        else:
            pairs = [(key, key if key in _QUALIFIED else None, value)]
        for where, name, v in pairs:
            if name is None:
                unknown.append(where)
            elif name in out and isinstance(out[name], Mapping) and isinstance(v, Mapping):
                out[name] = deep_merge(out[name], v)  # a table given both ways (env_config.a and env.config.b)
            elif name in out:
                raise ConfigError(f"config field {qualified_name(name)!r} is given twice (flat and in its section)")
            else:
                out[name] = v
    if unknown:
        allowed = "; ".join(f"[{s}] {sorted(keys)}" if s else f"top level {sorted(keys)}"
                            for s, keys in SECTIONS.items())
        raise ConfigError(f"unknown config key(s) {unknown} for TrainConfig; allowed keys: {allowed} "
                          "(each also flat, e.g. max_kl, env, env_config)")
    return out


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML-ish literals (numbers, true/false, lists, quoted strings), else a string."""
    lowered = text.strip()
    if lowered in ("true", "false"):
        return lowered == "true"
    try:
        return tomllib.loads(f"v = {lowered}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return ast.literal_eval(lowered)
    except (ValueError, SyntaxError):
        return text


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["a=1", "env_config.max_steps=300", "trpo.max_kl=0.02"]`` -> nested dict."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like key=value")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        if not all(parts):
            raise ConfigError(f"override key {key!r} is not a dotted name")
        node: dict[str, Any] = {}
        leaf = node
        for part in parts[:-1]:
            leaf[part] = {}
            leaf = leaf[part]
        leaf[parts[-1]] = parse_value(value)
        out = deep_merge(out, node)
    return out


def load_toml(path: str | Path) -> dict[str, Any]:
    """The table of TOML file ``path`` (a :class:`ConfigError` naming it if it is missing or malformed)."""
    p = Path(path)
    if p.is_dir():
        example = str(p / "R2-iatrpo.toml")
        raise ConfigError(f"config file {str(p)!r} is a directory; give a .toml file (e.g. {example!r})")
    if not p.is_file():
        raise ConfigError(f"config file {str(p)!r} does not exist")
    try:
        with p.open("rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"config file {str(p)!r} is not valid TOML: {error}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"config file {str(p)!r} is not a text file (not UTF-8); give a .toml file") from None


def build_config(*sources: Mapping[str, Any] | None) -> TrainConfig:
    """Deep-merge ``sources`` (each flat or sectioned; later wins) and validate them into a :class:`TrainConfig`."""
    merged: dict[str, Any] = {}
    for src in sources:
        if src:
            merged = deep_merge(merged, flatten(src))
    try:
        return from_dict(TrainConfig, merged)
    except ConfigError as error:
        raise ConfigError(_with_sections(str(error))) from None


def _with_sections(message: str) -> str:
    """``'TrainConfig.max_kl'`` in a validation message -> ``'trpo.max_kl'`` (the name a TOML file uses)."""
    return re.sub(r"'TrainConfig\.(\w+)'", lambda m: f"'{_QUALIFIED.get(m.group(1), m.group(1))}'", message)


def config_to_toml(config: TrainConfig) -> str:
    """The resolved config as sectioned TOML text (see the module docstring), written by tomli-w."""
    data = to_dict(config)
    document: dict[str, Any] = {}
    for section, keys in SECTIONS.items():
        values = {key: data[name] for key, name in keys.items() if name in data}
        if section:
            document[section] = values
        else:
            document.update(values)
    try:
        return tomli_w.dumps(document)
    except TypeError as error:  # a value TOML has no type for (an env_config entry such as None)
        raise ConfigError(f"cannot write the config to TOML: {error}") from None
