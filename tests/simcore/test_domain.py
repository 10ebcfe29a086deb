"""The domain contract and its registry: entry points, user domains, named conflicts."""

from __future__ import annotations

import dataclasses
import importlib.metadata
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from simcore import domain as registry
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.domain import Domain, DomainConflictError, DomainError, domain_of, get_domain, register_domain
from simcore.registry import ENVIRONMENTS, make_batched, make_scenario
from simcore.scenario import Scenario


@pytest.fixture
def clean_registry(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """The registry as loaded from the entry points, restored after the test."""
    registry.domains()
    monkeypatch.setattr(registry, "_registered", dict(registry._registered))
    monkeypatch.setattr(registry, "_by_env", dict(registry._by_env))
    yield


@dataclasses.dataclass(frozen=True)
class TinyDomain:
    """A user domain: robotnav's R2 under other env names."""

    name: str = "tiny"
    variants: tuple[str, ...] = ("T2",)
    agent_colours: dict[str, str] = dataclasses.field(default_factory=lambda: {"left": "red", "right": "green"})

    def make_scenario(self, variant: str, **config: Any) -> Scenario:
        return dataclasses.replace(get_domain("robotnav").make_scenario("R2", **config), name=variant)

    def agent_names(self, variant: str) -> tuple[str, ...]:
        return ("left", "right")

    def parallel_env(self, variant: str, render_mode: str | None = None, **config: Any) -> Any:
        from simcore.adapters import ParallelView

        return ParallelView(self.make_scenario(variant, **config), render_mode=render_mode)

    def batched_env(
        self, variant: str, num_envs: int = 1, *, solo: bool = False, seed: int | None = None, **config: Any
    ) -> BatchedMultiAgentEnv:
        return BatchedMultiAgentEnv(self.make_scenario(variant, **config), num_envs, solo=solo, seed=seed)

    def renderer(self, scenario: Scenario, **options: Any) -> Any:
        return lambda world, trails: np.zeros((4, 4, 3), dtype=np.uint8)


def test_the_shipped_domains_come_from_the_entry_points() -> None:
    assert dict(ENVIRONMENTS) == {
        "C2": "lanechange", "C2-fixed": "lanechange", "C3": "lanechange", "C4": "lanechange", "C-mix": "lanechange",
        "merge": "lanechange", "R2": "robotnav", "R3": "robotnav", "R4": "robotnav", "R-mix": "robotnav",
    }
    assert list(ENVIRONMENTS) == ["C-mix", "C2", "C2-fixed", "C3", "C4", "R-mix", "R2", "R3", "R4", "merge"]
    names = {p.name: p.value for p in registry.declared_entry_points()}
    assert names == {"lanechange": "lanechange.domain:DOMAIN", "robotnav": "robotnav.domain:DOMAIN"}
    for name in ("lanechange", "robotnav"):
        domain = get_domain(name)
        assert isinstance(domain, Domain)
        for variant in domain.variants:
            scenario = domain.make_scenario(variant)
            assert scenario.name == variant and domain_of(variant) is domain
            assert scenario.agent_names == domain.agent_names(variant)
            assert set(scenario.agent_names) <= set(domain.agent_colours)


def test_the_checkout_declares_what_pyproject_says() -> None:
    from simcore.config import tomllib

    declared = tomllib.loads((registry.Path(registry.__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert registry._checkout_entry_points() == declared["project"]["entry-points"]["iamarl.domains"]


def test_the_checkout_entry_points_replace_a_stale_install_of_iamarl_only(monkeypatch: pytest.MonkeyPatch) -> None:
    class Dist:
        def __init__(self, name: str) -> None:
            self.name = name

    def point(name: str, value: str, dist: str) -> importlib.metadata.EntryPoint:
        return importlib.metadata.EntryPoint(name, value, registry.ENTRY_POINT_GROUP)._for(Dist(dist))  # type: ignore[attr-defined]

    installed = [point("robotnav", "old.place:DOMAIN", "iamarl"), point("other", "other_pkg:DOMAIN", "other-dist")]
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda group: installed)
    got = {p.name: p.value for p in registry.declared_entry_points()}
    assert got == {"other": "other_pkg:DOMAIN", "lanechange": "lanechange.domain:DOMAIN",
                   "robotnav": "robotnav.domain:DOMAIN"}


def test_unknown_names_are_named_errors() -> None:
    known = r"\['C-mix', 'C2', 'C2-fixed', 'C3', 'C4', 'R-mix', 'R2', 'R3', 'R4', 'merge'\]"
    with pytest.raises(DomainError, match=rf"unknown environment 'R9'; choose one of {known}"):
        make_scenario("R9")
    with pytest.raises(ValueError, match="unknown domain 'nowhere'"):
        get_domain("nowhere")
    for name, variant in (("lanechange", "R2"), ("robotnav", "C2")):
        with pytest.raises(ValueError, match=f"unknown {name} variant '{variant}'"):
            get_domain(name).agent_names(variant)


def test_a_user_domain_registers_and_builds(clean_registry: None) -> None:
    tiny = register_domain(TinyDomain())
    assert register_domain(tiny) is tiny  # the same object again: nothing happens
    assert ENVIRONMENTS["T2"] == "tiny" and domain_of("T2") is tiny
    env = make_batched("T2", 3, seed=0)
    assert env.scenario.name == "T2" and env.num_envs == 3
    registry.unregister_domain("tiny")
    assert "T2" not in ENVIRONMENTS


def test_a_second_domain_under_a_taken_name_is_a_named_error(clean_registry: None) -> None:
    with pytest.raises(DomainConflictError, match="a domain named 'robotnav' is already registered"):
        register_domain(TinyDomain(name="robotnav", variants=("T2",)))
    register_domain(TinyDomain())
    with pytest.raises(DomainConflictError, match="a domain named 'tiny' is already registered"):
        register_domain(TinyDomain())  # equal but not the same object


def test_an_env_name_claimed_twice_is_a_named_error(clean_registry: None) -> None:
    with pytest.raises(DomainConflictError, match=r"claims env name\(s\) that other domains have: 'R2' \(robotnav\)"):
        register_domain(TinyDomain(variants=("T2", "R2")))
    assert "T2" not in ENVIRONMENTS  # nothing of a refused domain is kept


def test_an_object_that_is_no_domain_is_refused(clean_registry: None) -> None:
    with pytest.raises(DomainError, match=r"lacks \['variants', 'agent_colours'"):
        register_domain(type("Half", (), {"name": "half"})())  # type: ignore[arg-type]
    with pytest.raises(DomainError, match="distinct non-empty env names"):
        register_domain(TinyDomain(variants=("T2", "T2")))


def test_an_entry_point_must_load_a_domain_of_its_own_name(
    clean_registry: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    wrong = importlib.metadata.EntryPoint("nav", "robotnav.domain:DOMAIN", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "declared_entry_points", lambda: [wrong])
    monkeypatch.setattr(registry, "_loaded_entry_points", False)
    with pytest.raises(DomainError, match=r"entry point 'nav' .* loads a domain named 'robotnav'"):
        registry.domains()
    broken = importlib.metadata.EntryPoint("gone", "no_such_package.domain:DOMAIN", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "declared_entry_points", lambda: [broken])
    monkeypatch.setattr(registry, "_loaded_entry_points", False)
    with pytest.raises(DomainError, match=r"entry point gone = 'no_such_package.domain:DOMAIN' .* does not load"):
        registry.domains()


def test_the_renderers_draw_frames() -> None:
    for env in ("R2", "C2-fixed"):
        scenario = make_scenario(env)
        view = domain_of(env).parallel_env(env, render_mode="rgb_array")
        view.reset(seed=0)
        frame = domain_of(env).renderer(scenario)(view.batched, [np.zeros((scenario.num_agents, 2))])
        assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    with pytest.raises(ValueError, match="takes no options"):
        domain_of("R2").renderer(make_scenario("R2"), dpi=3)
