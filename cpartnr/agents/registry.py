"""Agent kinds by name, with lazy entry points (like Gymnasium's ``register``).

A kind is registered as ``"module:attr"``; the module is imported only when an agent of
that kind is made, so ``cpartnr --help`` stays fast. A factory is called as
``factory(agent_id, **options)`` and returns an :class:`~cpartnr.protocol.agent.Agent`;
an Agent class is its own factory. Agents are made before their episode and get it
through ``reset(view)``; a factory that needs the episode to build the agent (a plan, a
per-house model) takes a ``view`` parameter and is then called at each reset, with the
:class:`~cpartnr.protocol.agent.EpisodeView`.

Installed packages add kinds through the entry-point group ``cpartnr.agents``
(``mykind = "mypkg.agents:make_agent"`` in their ``pyproject.toml``); the group is read
once, when a kind is first looked up or listed. Where a kind is expected, a
``"module:attr"`` that is not a registered name is taken as a factory on ``sys.path``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Collection, Mapping, Sequence
from types import EllipsisType

from cpartnr.errors import CpartnrError, UnknownNameError
from cpartnr.plugins import load_factory
from cpartnr.plugins import parse_options as parse_options
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import (
    Agent,
    AgentUsage,
    CallRecord,
    EpisodeView,
    LogsCalls,
    Observation,
)

ENTRY_POINT_GROUP = "cpartnr.agents"
"""The entry-point group installed packages declare their agent kinds in."""

_REGISTRY: dict[str, str] = {}
_SOURCES: dict[str, str] = {}
_discovered = False


def register(name: str, entry_point: str, *, source: str = "cpartnr") -> None:
    """Register an agent kind; a duplicate name is an error.

    Args:
        name: the kind's name (``--robot NAME``).
        entry_point: ``"module:attr"`` of its factory or Agent class.
        source: who registered it (a distribution's name), for the duplicate error.
    """
    if name in _REGISTRY:
        raise ValueError(
            f"agent kind {name!r} is already registered (by {_SOURCES.get(name, 'cpartnr')}); "
            f"{source} cannot register it again"
        )
    if ":" not in entry_point:
        raise ValueError(f"entry point {entry_point!r} must be 'module:attr'")
    _REGISTRY[name] = entry_point
    _SOURCES[name] = source


def discover() -> None:
    """Read the ``cpartnr.agents`` entry points of the installed packages (once).

    Raises:
        CpartnrError: two installed packages (or one and a built-in kind) share a name.
    """
    global _discovered
    if _discovered:
        return
    _discovered = True
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        dist = ep.dist.name if ep.dist is not None else "an installed package"
        if _REGISTRY.get(ep.name) == ep.value:
            continue  # the same distribution seen twice on sys.path
        try:
            register(ep.name, ep.value, source=dist)
        except ValueError as exc:
            raise CpartnrError(f"entry point group {ENTRY_POINT_GROUP}: {exc}") from None


def kinds() -> tuple[str, ...]:
    """The registered agent kinds (built-in and installed), sorted."""
    discover()
    return tuple(sorted(_REGISTRY))


def source(name: str) -> str:
    """Who registered a kind (``cpartnr`` for the built-in ones)."""
    discover()
    return _SOURCES.get(name, "cpartnr")


def is_entry_point(text: str) -> bool:
    """Whether a kind is spelled as ``module:attr`` (and is not a registered name)."""
    discover()
    return text not in _REGISTRY and ":" in text


def _load(entry: str, what: str) -> Callable[..., Agent]:
    return load_factory(entry, f"agent {what}", "a factory or an Agent class")


def factory(name: str) -> Callable[..., Agent]:
    """The factory of a kind, or of a ``module:attr`` (imports its module now).

    Raises:
        UnknownNameError: neither a registered kind nor ``module:attr``.
        CpartnrError: the module cannot be imported or lacks the attribute.
    """
    discover()
    entry = _REGISTRY.get(name)
    if entry is None:
        if ":" not in name:
            raise UnknownNameError(
                f"unknown agent kind {name!r}; known kinds: {', '.join(kinds())}, "
                "or module:attr of a factory"
            )
        entry = name
    return _load(entry, f"kind {name!r}")


def make(name: str, agent_id: str, **options: object) -> Agent:
    """Make an agent of a registered kind (or of a ``module:attr`` factory)."""
    make_agent = factory(name)
    if takes_view(make_agent):
        return PerEpisode(name, make_agent, agent_id, options)
    return make_agent(agent_id, **options)


def takes_view(make_agent: Callable[..., Agent]) -> bool:
    """Whether a factory wants the episode's view (a parameter named ``view``).

    Answered once per factory: a sweep makes its agents anew for every episode.
    """
    try:
        found = _TAKES_VIEW.get(make_agent)
    except TypeError:  # an unhashable callable: asked every time
        return _has_view(make_agent)
    if found is None:
        found = _TAKES_VIEW[make_agent] = _has_view(make_agent)
    return found


def _has_view(make_agent: Callable[..., Agent]) -> bool:
    try:
        return "view" in inspect.signature(make_agent).parameters
    except (TypeError, ValueError):
        return False


_TAKES_VIEW: dict[Callable[..., Agent], bool] = {}


class PerEpisode:
    """An agent whose factory needs the episode: made anew at each ``reset(view)``."""

    def __init__(
        self,
        kind: str,
        make_agent: Callable[..., Agent],
        agent_id: str,
        options: Mapping[str, object],
    ) -> None:
        self.kind = kind
        self.agent_id = agent_id
        self._make = make_agent
        self._options = dict(options)
        self._agent: Agent | None = None

    def reset(self, view: EpisodeView) -> None:
        """Make this episode's agent, then reset it."""
        self._agent = self._make(self.agent_id, view=view, **self._options)
        self.kind = self._agent.kind
        self._agent.reset(view)

    async def act(self, observation: Observation) -> Action:
        """The episode's agent's action."""
        if self._agent is None:
            raise RuntimeError(f"{self.kind}: act called before reset")
        return await self._agent.act(observation)

    def usage(self) -> AgentUsage:
        """The episode's agent's usage (zeros before the first reset)."""
        return self._agent.usage() if self._agent is not None else AgentUsage()

    def drain_calls(self) -> Sequence[CallRecord]:
        """The model calls of the episode's agent, if it logs any."""
        if isinstance(self._agent, LogsCalls):
            return self._agent.drain_calls()
        return []


def check_options(
    name: str, options: Mapping[str, object], supplied: Collection[str] = (), agent_id: str = ""
) -> None:
    """Check that a kind's factory takes these options, before anything runs.

    The factory's signature decides; a factory that takes ``**options`` is probed by
    making one agent (so its own check, such as the scripted agents', speaks).

    Args:
        name: the kind.
        options: the user's options.
        supplied: the options the runner passes itself (an LLM agent's client).
        agent_id: the agent a probe is made for.

    Raises:
        CpartnrError: an option the factory does not take, naming it and the kind.
    """
    make_agent = factory(name)
    try:
        sig = inspect.signature(make_agent)
    except (TypeError, ValueError):
        return  # a builtin without a signature: it will speak for itself
    params = [p for p in sig.parameters.values() if p.name != "view"]
    if params and params[0].kind in (params[0].POSITIONAL_ONLY, params[0].POSITIONAL_OR_KEYWORD):
        params = params[1:]  # the agent id
    if any(p.kind is p.VAR_KEYWORD for p in params):
        if options and not takes_view(make_agent):
            try:
                make_agent(agent_id or "agent_0", **options)
            except (TypeError, ValueError) as exc:
                raise CpartnrError(f"agent kind {name!r}: {exc}") from None
        return
    named = {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    for option in options:
        if option not in named or option in supplied:
            takes = sorted(named - set(supplied))
            known = f" (it takes: {', '.join(takes)})" if takes else " (it takes none)"
            raise CpartnrError(f"agent kind {name!r} has no option {option!r}{known}")
    check_types(name, make_agent, {p.name: p for p in params}, options)


def check_types(
    name: str,
    make_agent: Callable[..., object],
    params: Mapping[str, inspect.Parameter],
    options: Mapping[str, object],
) -> None:
    """Check each option's value against its parameter's annotation (pydantic, lax mode).

    Raises:
        CpartnrError: a value its annotation does not accept, naming the option and the type.
    """
    import typing

    from pydantic import ConfigDict, ValidationError, create_model

    target = make_agent.__init__ if inspect.isclass(make_agent) else make_agent
    try:
        hints = typing.get_type_hints(target)
    except Exception:  # an annotation that does not resolve: check what does
        hints = {}
    fields: dict[str, tuple[object, EllipsisType]] = {}
    for option in options:
        param = params.get(option)
        if param is None:
            continue
        annotation = hints.get(option, param.annotation)
        if annotation is inspect.Parameter.empty or isinstance(annotation, str):
            continue
        fields[option] = (annotation, ...)
    if not fields:
        return
    try:
        model = create_model(
            "AgentOptions",
            __config__=ConfigDict(arbitrary_types_allowed=True),
            **fields,  # type: ignore[call-overload]  # annotations read at run time
        )
        model.model_validate({k: options[k] for k in fields})
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        option = str(err["loc"][0]) if err["loc"] else "?"
        wanted = getattr(fields[option][0], "__name__", str(fields[option][0]))
        raise CpartnrError(
            f"agent kind {name!r}: option {option}={options[option]!r} is not a valid "
            f"{wanted} ({err['msg']})"
        ) from None
    except Exception:  # an annotation pydantic cannot check: the factory will speak
        return


# The built-in kinds. Their modules are imported only when used.
register("script", "cpartnr.agents.script:ScriptAgent")
register("scripted", "cpartnr.agents.scripted:make_scripted")
register("oracle", "cpartnr.agents.oracle:OracleAgent")
register("llm", "cpartnr.agents.llm.agent:make_llm_agent")
register("browser", "cpartnr.web.agent:make_browser")  # a person, in a web page (cpartnr[web])
