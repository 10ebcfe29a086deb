"""The domain contract: what a domain package provides, and the registry that finds domains.

A *domain* is a family of scenarios on the shared core (``lanechange``: C2 and C2-fixed;
``robotnav``: R2 and R3). It implements :class:`Domain` and is found in one of two ways:

* an entry point in the group :data:`ENTRY_POINT_GROUP` (``iamarl.domains``) naming the
  domain object, declared in the distribution's ``pyproject.toml``::

      [project.entry-points."iamarl.domains"]
      lanechange = "lanechange.domain:DOMAIN"

  loaded lazily (:mod:`importlib.metadata`) the first time a domain or an env name is
  looked up. A source checkout whose installed metadata predates an entry point (an
  editable install made before it was declared; ``pip install -e .`` refreshes it) still
  finds the entry points its own ``pyproject.toml`` declares;
* :func:`register_domain` for a domain defined in user code.

Domain names and env names (the domains' variants) are unique across all domains: a
second, different domain under a name already taken, or an env name claimed by two
domains, raises :class:`DomainConflictError`. Registering the same object again is a
no-op. The core imports no domain package: domains are named only by their entry points.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.config import tomllib
from simcore.scenario import Scenario

ENTRY_POINT_GROUP = "iamarl.domains"
DISTRIBUTION = "iamarl"

RenderFn = Callable[[BatchedMultiAgentEnv, list[np.ndarray]], np.ndarray]
"""Draws one RGB frame ``[H, W, 3]`` of a one-env batch and the agents' trails (as ``simcore.adapters``)."""


class DomainError(ValueError):
    """A domain or env name is unknown, or a domain object does not fulfil :class:`Domain`."""


class DomainConflictError(DomainError):
    """A domain name or an env name is claimed twice."""


@runtime_checkable
class Domain(Protocol):
    """What every domain package provides (``lanechange.domain``, ``robotnav.domain`` implement it).

    Attributes:
        name: the domain's name, e.g. ``"robotnav"`` (unique across domains).
        variants: its env names, e.g. ``("R2", "R3")`` (unique across domains).
        agent_colours: a colour (any matplotlib colour) per agent name, for figures.
    """

    name: str
    variants: tuple[str, ...]
    agent_colours: Mapping[str, str]

    def make_scenario(self, variant: str, **config: Any) -> Scenario:
        """The scenario of ``variant`` with ``config`` overrides (validated; unknown keys raise)."""
        ...

    def agent_names(self, variant: str) -> tuple[str, ...]:
        """The agents of ``variant``, in index order."""
        ...

    def parallel_env(self, variant: str, render_mode: str | None = None, **config: Any) -> Any:
        """The PettingZoo ``ParallelEnv`` of ``variant``."""
        ...

    def batched_env(
        self, variant: str, num_envs: int = 1, *, solo: bool = False, seed: int | None = None, **config: Any
    ) -> BatchedMultiAgentEnv:
        """The batched training env of ``variant``."""
        ...

    def renderer(self, scenario: Scenario, **options: Any) -> RenderFn:
        """A frame renderer for ``scenario`` (``options``: the domain's rendering settings)."""
        ...


_REQUIRED = ("name", "variants", "agent_colours", "make_scenario", "agent_names", "parallel_env", "batched_env",
             "renderer")
_registered: dict[str, Domain] = {}
_by_env: dict[str, str] = {}
_loaded_entry_points = False


def _check(domain: object) -> Domain:
    missing = [attr for attr in _REQUIRED if not hasattr(domain, attr)]
    if missing:
        raise DomainError(f"{domain!r} is not a Domain: it lacks {missing} (see simcore.domain.Domain)")
    assert isinstance(domain, Domain)
    if not isinstance(domain.name, str) or not domain.name:
        raise DomainError(f"domain {domain!r} must have a non-empty string name, got {domain.name!r}")
    variants = tuple(domain.variants)
    if not variants or not all(isinstance(v, str) and v for v in variants) or len(set(variants)) != len(variants):
        raise DomainError(f"domain {domain.name!r} must list distinct non-empty env names, got {domain.variants!r}")
    return domain


def register_domain(domain: Domain) -> Domain:
    """Add ``domain`` to the registry; returns it.

    Raises :class:`DomainConflictError` if another domain already has its name or one of
    its env names, :class:`DomainError` if it does not fulfil :class:`Domain`.
    """
    domain = _check(domain)
    current = _registered.get(domain.name)
    if current is domain:
        return domain
    if current is not None:
        raise DomainConflictError(
            f"a domain named {domain.name!r} is already registered ({current!r}); cannot register {domain!r}")
    taken = {v: _by_env[v] for v in domain.variants if v in _by_env}
    if taken:
        raise DomainConflictError(
            f"domain {domain.name!r} claims env name(s) that other domains have: "
            + ", ".join(f"{v!r} ({owner})" for v, owner in taken.items()))
    _registered[domain.name] = domain
    for variant in domain.variants:
        _by_env[variant] = domain.name
    return domain


def unregister_domain(name: str) -> None:
    """Remove the domain ``name`` (for tests and interactive use); unknown names raise :class:`DomainError`."""
    _load_entry_points()
    if name not in _registered:
        raise DomainError(f"no domain named {name!r}; registered: {sorted(_registered)}")
    domain = _registered.pop(name)
    for variant in domain.variants:
        _by_env.pop(variant, None)


def _checkout_entry_points() -> dict[str, str]:
    """``{name: "module:attr"}`` the source checkout's ``pyproject.toml`` declares (empty if none)."""
    pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
    if not pyproject.is_file():
        return {}
    try:
        with pyproject.open("rb") as f:
            project = tomllib.load(f).get("project", {})
    except (OSError, tomllib.TOMLDecodeError):
        return {}
    if project.get("name") != DISTRIBUTION:
        return {}
    declared = project.get("entry-points", {}).get(ENTRY_POINT_GROUP, {})
    return {str(k): str(v) for k, v in declared.items()}


def declared_entry_points() -> list[importlib.metadata.EntryPoint]:
    """The entry points of :data:`ENTRY_POINT_GROUP`: installed ones, then the checkout's own not yet installed.

    Where the installed ``iamarl`` metadata and the checkout's ``pyproject.toml`` give one
    name different targets, the checkout's wins: it describes the code that is imported.
    """
    installed = list(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))
    checkout = _checkout_entry_points()
    points = []
    for point in installed:
        ours = point.dist is not None and point.dist.name == DISTRIBUTION
        if not (ours and point.name in checkout):
            points.append(point)
    points += [importlib.metadata.EntryPoint(name, value, ENTRY_POINT_GROUP) for name, value in checkout.items()]
    return points


def _load_entry_points() -> None:
    global _loaded_entry_points
    if _loaded_entry_points:
        return
    _loaded_entry_points = True  # before loading: a domain module may look domains up while it imports
    for point in declared_entry_points():
        try:
            domain = point.load()
        except (ImportError, AttributeError) as error:
            raise DomainError(f"entry point {point.name} = {point.value!r} of {ENTRY_POINT_GROUP!r} does not "
                              f"load: {error}") from error
        if getattr(domain, "name", None) != point.name:
            raise DomainError(f"entry point {point.name!r} of {ENTRY_POINT_GROUP!r} loads a domain named "
                              f"{getattr(domain, 'name', None)!r}; the two names must agree")
        register_domain(domain)


def domains() -> dict[str, Domain]:
    """Every domain by name (loads the entry points on first use)."""
    _load_entry_points()
    return dict(_registered)


def get_domain(name: str) -> Domain:
    """The domain called ``name``; :class:`DomainError` lists the known ones otherwise."""
    _load_entry_points()
    if name not in _registered:
        raise DomainError(f"unknown domain {name!r}; registered: {sorted(_registered)}")
    return _registered[name]


def domain_of(env_name: str) -> Domain:
    """The domain whose variants include ``env_name``."""
    _load_entry_points()
    if env_name not in _by_env:
        raise DomainError(f"unknown environment {env_name!r}; choose one of {sorted(_by_env)}")
    return _registered[_by_env[env_name]]


class EnvNames(Mapping[str, str]):
    """A live, read-only view ``{env name: domain name}`` of the registry (loads lazily)."""

    def __getitem__(self, env_name: str) -> str:
        _load_entry_points()
        return _by_env[env_name]

    def __iter__(self) -> Iterator[str]:
        _load_entry_points()
        return iter(sorted(_by_env))

    def __len__(self) -> int:
        _load_entry_points()
        return len(_by_env)

    def __repr__(self) -> str:
        return f"EnvNames({dict(self)!r})"
