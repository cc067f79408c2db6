"""Channel models and feedback modes by name, with lazy entry points (like agent kinds).

A name is registered as ``"module:attr"`` of a factory; the module is imported only when a
model is made. A channel factory is called as ``factory(**options)`` (``--channel-option
k=v``) and returns a :class:`~cpartnr.protocol.channel.ChannelModel`; a feedback factory
as ``factory(preset=...)`` when it takes a ``preset`` (the ``feedback_preset`` option) and
returns a :class:`~cpartnr.protocol.channel.FeedbackModel`. A class is its own factory.

Installed packages add names through the entry-point groups ``cpartnr.channels`` and
``cpartnr.feedback`` (``mychannel = "mypkg.channel:MyChannel"`` in their
``pyproject.toml``), read once, when a name is first looked up. Where a name is expected, a
``"module:attr"`` that is not a registered name is taken as a factory on ``sys.path``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from functools import lru_cache
from typing import Literal, TypeGuard

from cpartnr.errors import CpartnrError, UnknownNameError
from cpartnr.plugins import load_factory
from cpartnr.protocol.channel import (
    CHANNEL_LAWS,
    FEEDBACK_LAWS,
    ChannelModel,
    ChannelSettings,
    FeedbackModel,
)


class Registry:
    """Names -> ``module:attr`` of factories, built-in and from one entry-point group."""

    def __init__(self, what: str, group: str) -> None:
        self.what = what
        self.group = group
        self._entries: dict[str, str] = {}
        self._sources: dict[str, str] = {}
        self._discovered = False

    def register(self, name: str, entry_point: str, *, source: str = "cpartnr") -> None:
        """Register a name; a duplicate is an error."""
        if name in self._entries:
            raise ValueError(
                f"{self.what} {name!r} is already registered (by {self._sources[name]}); "
                f"{source} cannot register it again"
            )
        if ":" not in entry_point:
            raise ValueError(f"entry point {entry_point!r} must be 'module:attr'")
        self._entries[name] = entry_point
        self._sources[name] = source

    def discover(self) -> None:
        """Read the group's entry points of the installed packages (once)."""
        if self._discovered:
            return
        self._discovered = True
        from importlib.metadata import entry_points

        for ep in sorted(entry_points(group=self.group), key=lambda e: e.name):
            dist = ep.dist.name if ep.dist is not None else "an installed package"
            if self._entries.get(ep.name) == ep.value:
                continue
            try:
                self.register(ep.name, ep.value, source=dist)
            except ValueError as exc:
                raise CpartnrError(f"entry point group {self.group}: {exc}") from None

    def names(self) -> tuple[str, ...]:
        """The registered names, sorted."""
        self.discover()
        return tuple(sorted(self._entries))

    def source(self, name: str) -> str:
        """Who registered a name (``cpartnr`` for the built-ins)."""
        self.discover()
        return self._sources.get(name, "cpartnr")

    def check_name(self, name: str) -> None:
        """Raise ValueError unless ``name`` is registered or spelled ``module:attr``."""
        if name in self._entries or ":" in name:
            return
        self.discover()
        if name not in self._entries:
            raise ValueError(
                f"unknown {self.what} {name!r}; use one of {', '.join(self.names())} "
                "or module:attr of a factory"
            )

    def factory(self, name: str) -> Callable[..., object]:
        """The factory of a name or a ``module:attr`` (imports its module now).

        Raises:
            UnknownNameError: neither registered nor ``module:attr``.
            CpartnrError: the module cannot be imported or lacks the attribute.
        """
        entry = self._entries.get(name)
        if entry is None:
            self.discover()
            entry = self._entries.get(name)
        if entry is None:
            try:
                self.check_name(name)
            except ValueError as exc:
                raise UnknownNameError(str(exc)) from None
            entry = name
        return _load(entry, f"{self.what} {name!r}")

    def check_options(self, name: str, options: Mapping[str, object]) -> None:
        """Check that the factory takes these options, by its signature, then by a call.

        Raises:
            CpartnrError: an option it does not take (naming those it takes), or a value
                it refuses (its own message).
        """
        make = self.factory(name)
        try:
            params = list(inspect.signature(make).parameters.values())
        except (TypeError, ValueError):
            params = []
        if params and not any(p.kind is p.VAR_KEYWORD for p in params):
            named = [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
            for option in options:
                if option not in named:
                    takes = f"it takes: {', '.join(named)}" if named else "it takes none"
                    raise CpartnrError(f"{self.what} {name!r} has no option {option!r} ({takes})")
        try:
            make(**options)
        except (TypeError, ValueError) as exc:
            raise CpartnrError(f"{self.what} {name!r}: {exc}") from None


def _load(entry: str, what: str) -> Callable[..., object]:
    return load_factory(entry, what, "a factory or a class")


CHANNELS = Registry("channel model", "cpartnr.channels")
"""The channel models: ``partnr`` (the default), ``walls``, ``fading`` and installed ones."""
FEEDBACK = Registry("feedback mode", "cpartnr.feedback")
"""The feedback modes: the four conditions' modes and installed ones."""
DEFAULT_CHANNEL = "partnr"

CHANNELS.register("partnr", "cpartnr.sim.channel_models:PartnrChannel")
CHANNELS.register("walls", "cpartnr.sim.channel_models:WallsChannel")
CHANNELS.register("fading", "cpartnr.sim.channel_models:FadingChannel")
for _mode in ("opaque", "binary", "causal", "traceable"):
    FEEDBACK.register(_mode, f"cpartnr.sim.channel_models:{_mode}")


def _checked_waivers(what: str, obj: ChannelModel | FeedbackModel, laws: tuple[str, ...]) -> None:
    unknown = sorted(set(obj.waives) - set(laws))
    if unknown:
        raise CpartnrError(
            f"{what} {obj.name!r} waives an unknown law {unknown[0]!r}; "
            f"the laws are {', '.join(laws)}"
        )


@lru_cache(maxsize=64)
def _channel_factory(name: str) -> Callable[..., object]:
    return CHANNELS.factory(name)


def _is_channel(obj: object) -> TypeGuard[ChannelModel]:
    """ChannelModel's shape, checked by attribute (``isinstance`` on a Protocol is slow)."""
    return (
        isinstance(getattr(obj, "name", None), str)
        and isinstance(getattr(obj, "waives", None), Mapping)
        and callable(getattr(obj, "deliver", None))
    )


def make_channel(name: str, options: Mapping[str, object] | None = None) -> ChannelModel:
    """A channel model by name (or ``module:attr``) made with its options.

    Made anew for every episode (the courier's): the factory is looked up once per name.

    Raises:
        CpartnrError: unknown, not loadable, refuses its options, or not a ChannelModel.
    """
    make = _channel_factory(name)
    try:
        model = make(**options) if options else make()
    except (TypeError, ValueError) as exc:
        raise CpartnrError(f"channel model {name!r}: {exc}") from None
    if not _is_channel(model):
        raise CpartnrError(
            f"channel model {name!r}: its factory made {type(model).__name__}, which lacks "
            "name, waives or deliver(send)"
        )
    if model.waives:
        _checked_waivers("channel model", model, CHANNEL_LAWS)
    return model


@lru_cache(maxsize=32)
def make_feedback(name: str, preset: str) -> FeedbackModel:
    """A feedback mode by name (or ``module:attr``) in a wording preset (made once).

    Raises:
        CpartnrError: unknown, not loadable, or not a FeedbackModel.
    """
    make = FEEDBACK.factory(name)
    try:
        takes_preset = "preset" in inspect.signature(make).parameters
    except (TypeError, ValueError):
        takes_preset = False
    mode = make(preset=preset) if takes_preset else make()
    if not isinstance(mode, FeedbackModel):
        raise CpartnrError(
            f"feedback mode {name!r}: its factory made {type(mode).__name__}, which lacks "
            "name, refines, waives or observe(delivery, range_m=)"
        )
    _checked_waivers("feedback mode", mode, FEEDBACK_LAWS)
    return mode


_SETTINGS: dict[tuple[object, ...], ChannelSettings] = {}


def channel_settings(
    range_m: float,
    range_metric: Literal["euclidean", "geodesic"],
    wake_up: bool,
    loss_probability: float,
    latency: int,
    max_chars: int | None,
    same_room_only: bool,
) -> ChannelSettings:
    """The (immutable) ChannelSettings of these values, made once per process."""
    key = (range_m, range_metric, wake_up, loss_probability, latency, max_chars, same_room_only)
    found = _SETTINGS.get(key)
    if found is None:
        found = _SETTINGS[key] = ChannelSettings(*key)
    return found
