"""The training algorithms behind one interface (:class:`Algorithm`), registered by name; torch-free.

==============  =========================================  ==============================
algorithm       phases (``stage``: folder)                 model of each phase
==============  =========================================  ==============================
``matrpo``      0: the run folder                          full-obs actor, centralised critic
``iatrpo``      1: ``stage1/`` (solo), 2: the run folder   1: SA (own + goal); 2: MA residual
                (stage 1 skipped with ``stage1_dir``)      on the frozen stage-1 SA module
                (stage 2 partner-robust with
                ``stage2_partners``)
``independent`` 0: the run folder                          full-obs actor and critic
==============  =========================================  ==============================

The config's ``ma_module`` (a set module instead of the MLP, :mod:`trainers.set_networks`)
applies to every model that reads the others; IATRPO's stage 1 reads none and stays an MLP.
MATRPO's centralised set critic reads each other agent as an element (own + goal, action,
active flag) instead of its whole observation.

An algorithm says which :class:`Phase` s it trains (one TRPO training of one model each, in
order), the :class:`~trainers.model_spec.ModelSpec` of each phase's model, where a phase
comes from a finished run instead of being trained (:class:`Pretrained`), and the policy
view evaluation uses (:meth:`Algorithm.policy_view`; ``sa_only`` for an algorithm with
a single-agent module). A phase's checkpoints (``<phase dir>/checkpoints/``) and final
model (``<phase dir>/final/model.pt``) hold that phase's model, whose spec carries the
previous phase's model as its frozen ``base`` when the phase builds on it
(``Phase.on_previous``), and the phase's ``stage`` in their metadata.

:data:`ALGORITHMS` is the one list of algorithm names, in the order of the paper's tables.
The trainer, the config and the command line look algorithms up with
:func:`get_algorithm`; nothing outside this module compares algorithm names. A new
algorithm subclasses :class:`Algorithm` and calls :func:`register`.

**Partner-robust IATRPO** (beyond the paper; ``docs/cross-play.md``) is IATRPO with the
config field ``stage2_partners`` (finished runs of the same env, population A) and
``stage2_partner_share``: in that share of the stage-2 envs the learner plays one slot and a
frozen partner, drawn per episode from the population, plays the others
(:mod:`trainers.partners`); its stage-2 phase has ``partners = True``. It keeps the name
``iatrpo`` (its runs are IATRPO runs with one more config field; :data:`ALGORITHMS`, which
``iamarl reproduce`` trains by default, stays the paper's three), only IATRPO accepts the
field, and :meth:`Algorithm.label` names such a run ``iatrpo+partners`` (``iatrpo+teacher`` for one
whose stage 2 first imitates ``stage2_teacher``, :mod:`trainers.imitation`; the cross-play
matrix labels its runs so).
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from simcore.batched_env import ACTION_DIM
from simcore.config import ConfigError
from simcore.observation import ObservationLayout
from trainers.frames import is_identity
from trainers.model_spec import AGENT_ELEMENT_DIM, ModelSettings, ModelSpec

if TYPE_CHECKING:
    from trainers.config import TrainConfig
    from trainers.models import ActorCritic


@dataclass(frozen=True)
class Phase:
    """One TRPO training of one model."""

    stage: int  # 0: single-phase algorithm; 1, 2: IATRPO stages
    directory: Path
    iterations: int
    solo: bool  # trained in the env's solo mode (every agent alone in its own world)
    max_kl: float
    offset: int  # global iteration number before this phase
    on_previous: bool = False  # the model wraps the previous phase's final model, frozen, as its base
    partners: bool = False  # frozen partners play the other slot(s) of some envs (cfg.stage2_partners)
    continues: bool = False  # trains the previous phase's final model itself further (a curriculum step)
    env_config: tuple[tuple[str, Any], ...] = ()  # this phase's env overrides (a curriculum level)
    seed_stream: int | None = None  # the phase's seeds' stream (None: its stage)

    @property
    def stream(self) -> int:
        return self.stage if self.seed_stream is None else self.seed_stream


CURRICULUM_SEED_STREAM = 100
"""Seed stream of the k-th curriculum phase: this + k (the last phase keeps its stage's)."""


def with_curriculum(cfg: TrainConfig, run_dir: Path, last: Phase) -> list[Phase]:
    """The curriculum phases of ``cfg`` (:attr:`~trainers.config.TrainConfig.curriculum`) before
    ``last``, the phase at the run's own level: the first builds its model as ``last`` would
    (fresh, or on the previous phase), each later one and ``last`` continue the one before."""
    steps = cfg.curriculum
    if not steps:
        return [last]
    phases = []
    offset = last.offset
    for k, (level, iterations) in enumerate(steps):
        phases.append(Phase(last.stage, run_dir / "curriculum" / f"{k + 1}-{level}", iterations, last.solo,
                            last.max_kl, offset, on_previous=last.on_previous and k == 0, partners=last.partners,
                            continues=k > 0, env_config=(("traffic", level),),
                            seed_stream=CURRICULUM_SEED_STREAM + k))  # fmt: skip
        offset += iterations
    phases.append(dataclasses.replace(last, offset=offset, on_previous=False, continues=True))
    return phases


@dataclass(frozen=True)
class Pretrained:
    """A phase taken from a finished run, not trained: the first of ``directories`` whose final model is ``stage``."""

    stage: int
    directories: tuple[Path, ...]  # phase folders (each holding final/model.pt), tried in order
    description: str  # what it is, for error messages ("IATRPO stage 1")


class Algorithm(ABC):
    """One training algorithm (see the module docstring)."""

    name: ClassVar[str]
    title: ClassVar[str]  # as the paper writes it
    has_single_agent_module: ClassVar[bool] = False  # its final policy holds a frozen SA module (sa_only)

    @abstractmethod
    def phases(self, cfg: TrainConfig, run_dir: Path) -> list[Phase]:
        """The phases that train a run of ``cfg`` into ``run_dir``, in order."""

    @abstractmethod
    def model_spec(
        self, stage: int, layout: ObservationLayout, num_agents: int, settings: ModelSettings,
        base: ModelSpec | None = None,
    ) -> ModelSpec:
        """The model of phase ``stage`` on observations of ``layout`` (``base``: the previous phase's spec)."""

    def pretrained(self, cfg: TrainConfig) -> Pretrained | None:
        """The model the first phase builds on when it comes from elsewhere (None: it is trained)."""
        return None

    def label(self, cfg: TrainConfig) -> str:
        """How reports name the training of a run of ``cfg`` (the algorithm's name, or a variant of it)."""
        return self.name

    def policy_view(self, model: ActorCritic, *, sa_only: bool = False) -> ActorCritic:
        """The module whose mean and log-std are the policy evaluation runs (``sa_only``: the SA module)."""
        if sa_only:
            raise ValueError(f"sa_only=True needs a policy with a single-agent module (IATRPO stage 2); "
                             f"this one is {self.name!r}")
        return model


class SinglePhase(Algorithm, ABC):
    """An algorithm that trains one model in one phase (stage 0) for ``iterations`` in the run folder."""

    def phases(self, cfg: TrainConfig, run_dir: Path) -> list[Phase]:
        for name in ("stage2_init", "stage2_partners", "stage2_teacher", "stage2_action_gain_spread"):
            if getattr(cfg, name):
                raise ConfigError(f"config field {name!r} is for a curriculum's stage 2; {self.name} has one phase "
                                  "(iatrpo has a stage 2)")
        return with_curriculum(cfg, run_dir, Phase(0, run_dir, cfg.iterations, False, cfg.max_kl, 0))


class MATRPO(SinglePhase):
    """Multi-agent TRPO: every agent's actor sees its full observation; a centralised critic."""

    name = "matrpo"
    title = "MATRPO"

    def model_spec(
        self, stage: int, layout: ObservationLayout, num_agents: int, settings: ModelSettings,
        base: ModelSpec | None = None,
    ) -> ModelSpec:
        full = tuple(range(layout.size))
        per_other = AGENT_ELEMENT_DIM if settings.ma_module != "mlp" else layout.size + ACTION_DIM
        extra = (num_agents - 1) * per_other
        return ModelSpec(num_agents=num_agents, obs_dim=layout.size, actor_cols=full, critic_cols=full,
                         central_critic=num_agents > 1, central_extra=extra, **settings.spec_fields())


def stage1_home(run_dir: Path) -> Path:
    """Where the stage 1 of the finished IATRPO run ``run_dir`` lives: its own folder, or the
    ``stage1_dir`` / ``stage2_init`` run it took stage 1 from (followed back)."""
    from trainers.runfolder import is_run_folder, read_config

    if not is_run_folder(run_dir):
        return run_dir
    home = run_dir
    for cfg in stage2_lineage(read_config(run_dir)):
        if cfg.stage1_dir:
            return Path(cfg.stage1_dir)
        if cfg.stage2_init:
            home = Path(cfg.stage2_init)
    return home


def stage2_lineage(cfg: TrainConfig, depth: int = 0) -> list[TrainConfig]:
    """``cfg`` and the configs of the runs whose stage 2 it continues (``stage2_init``, followed
    back while the folders are there)."""
    from trainers.runfolder import is_run_folder, read_config

    if depth > 16 or not cfg.stage2_init or not is_run_folder(cfg.stage2_init):
        return [cfg]
    return [cfg, *stage2_lineage(read_config(cfg.stage2_init), depth + 1)]


class IATRPO(Algorithm):
    """The interaction-aware curriculum: stage 1 trains a single-agent (SA) module alone, stage 2 an MA residual."""

    name = "iatrpo"
    title = "IATRPO"
    has_single_agent_module = True

    def phases(self, cfg: TrainConfig, run_dir: Path) -> list[Phase]:
        kl1, kl2 = cfg.stage_max_kl
        phases = []
        offset = 0
        if not (cfg.stage1_dir or cfg.stage2_init):
            phases.append(Phase(1, run_dir / "stage1", cfg.stage1_iterations, True, kl1, 0))
            offset = cfg.stage1_iterations
        stage2 = Phase(2, run_dir, cfg.stage2_iterations, False, kl2, offset, on_previous=True,
                       partners=bool(cfg.stage2_partners))
        return phases + with_curriculum(cfg, run_dir, stage2)

    def model_spec(
        self, stage: int, layout: ObservationLayout, num_agents: int, settings: ModelSettings,
        base: ModelSpec | None = None,
    ) -> ModelSpec:
        common = {"num_agents": num_agents, "obs_dim": layout.size, **settings.spec_fields()}
        if stage == 1:  # reads no others: the SA module is an MLP whatever the MA module
            own_goal = tuple(range(layout.own_and_goal.start, layout.own_and_goal.stop))
            return ModelSpec(actor_cols=own_goal, critic_cols=own_goal, **{**common, "ma_module": "mlp"})
        if base is None:
            raise ValueError("IATRPO stage 2 needs the stage-1 model spec as base")
        own = tuple(range(layout.own.start, layout.own.stop))
        others = tuple(range(layout.others.start, layout.others.stop))
        return ModelSpec(actor_cols=own + others, critic_cols=own + others, residual=True, base=base, **common)

    def pretrained(self, cfg: TrainConfig) -> Pretrained | None:
        if not (cfg.stage1_dir or cfg.stage2_init):
            return None
        root = Path(cfg.stage1_dir) if cfg.stage1_dir else stage1_home(Path(cfg.stage2_init))
        return Pretrained(1, (root, root / "stage1"), f"{self.title} stage 1")

    def label(self, cfg: TrainConfig) -> str:
        """``iatrpo``, ``iatrpo+symmetric`` (agent_frames), ``iatrpo+partners`` (stage2_partners),
        ``iatrpo+teacher`` (stage2_teacher), ``iatrpo+action-gains`` (stage2_action_gain_spread) or a combination;
        a run that continues another's stage 2 (``stage2_init``) also carries what that run did."""
        lineage = stage2_lineage(cfg)
        partners = any(c.stage2_partners for c in lineage)
        teacher = any(c.stage2_teacher for c in lineage)
        symmetric = any(not is_identity(c.agent_frames) for c in lineage)
        gains = any(c.stage2_action_gain_spread for c in lineage)
        return (self.name + ("+symmetric" if symmetric else "") + ("+partners" if partners else "")
                + ("+teacher" if teacher else "") + ("+action-gains" if gains else ""))

    def policy_view(self, model: ActorCritic, *, sa_only: bool = False) -> ActorCritic:
        if not sa_only:
            return model
        if model.base is None:
            raise ValueError("sa_only=True needs an IATRPO stage-2 policy; this one is a stage-1 model")
        return model.base


class Independent(SinglePhase):
    """Independent TRPO: every agent learns alone on its full observation."""

    name = "independent"
    title = "Independent TRPO"

    def model_spec(
        self, stage: int, layout: ObservationLayout, num_agents: int, settings: ModelSettings,
        base: ModelSpec | None = None,
    ) -> ModelSpec:
        full = tuple(range(layout.size))
        return ModelSpec(num_agents=num_agents, obs_dim=layout.size, actor_cols=full, critic_cols=full,
                         **settings.spec_fields())


_REGISTRY: dict[str, Algorithm] = {}


def register(algorithm: Algorithm) -> Algorithm:
    """Add ``algorithm`` under its ``name`` (an error if that name is taken)."""
    if algorithm.name in _REGISTRY:
        raise ValueError(f"an algorithm named {algorithm.name!r} is already registered")
    _REGISTRY[algorithm.name] = algorithm
    return algorithm


def get_algorithm(name: str) -> Algorithm:
    """The registered algorithm called ``name``."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {list(_REGISTRY)}") from None


for _algorithm in (MATRPO(), IATRPO(), Independent()):
    register(_algorithm)

ALGORITHMS: tuple[str, ...] = tuple(_REGISTRY)
"""The algorithm names, in the order of the paper's tables (MATRPO, IATRPO, independent TRPO)."""
