"""Scenario model: the catalogue in ``envs/`` and bring-your-own networks.

A :class:`Scenario` is a SUMO network plus the facts the environment needs about it:
which lanes are mainline and which are non-mainline (ramp, acceleration lane; on a
roundabout the entry and exit roads), where traffic enters and leaves, and the segment
constants of the paper (lengths, the congested speed of the efficiency reward). Networks are always built by SUMO's own
``netconvert`` from plain-XML sources and cached by content hash (:mod:`saint_torchrl.environment.networks`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path

from saint_torchrl.environment.malformed import EMPTY, MalformedFileError, describe_file
from saint_torchrl.environment.networks import PLAIN_XML_ROOTS, RoadNetwork, build_network
from saint_torchrl.environment.roundabout import check_arms

__all__ = [
    "MAINLINE",
    "NON_MAINLINE",
    "OUTSIDE",
    "Scenario",
    "available_scenarios",
    "catalogue_dir",
]

logger = logging.getLogger(__name__)

MAINLINE, NON_MAINLINE, OUTSIDE = 0, 1, -1
SCENARIO_KINDS = ("onramp", "offramp", "roundabout")
METADATA_REMEDY = "copy envs/onramp/scenario.toml and edit it (CONTRIBUTING.md, Add a scenario)"


def catalogue_dir() -> Path:
    """The folder holding one sub-folder per catalogue scenario.

    An installed wheel carries it as ``saint_torchrl/_envs``; a source checkout has it
    at the repository root as ``envs/``. ``SAINT_TORCHRL_ENVS`` overrides both.
    """
    override = os.environ.get("SAINT_TORCHRL_ENVS")
    if override:
        return Path(override)
    package = Path(__file__).resolve().parent.parent  # saint_torchrl/
    packaged = package / "_envs"
    if packaged.is_dir():
        return packaged
    return package.parent / "envs"


def available_scenarios() -> list[str]:
    """Names of the catalogue scenarios (folders with a ``scenario.toml``)."""
    root = catalogue_dir()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / "scenario.toml").is_file())


ROAD_EDGE_FIELDS = ("entry_edge", "exit_edge", "ramp_edge")


POSITIVE_FIELDS = ("segment_length", "ramp_length", "congested_speed", "speed_limit")


def _check_types(fields: Mapping) -> None:
    """``ValueError`` naming the field for a value of the wrong kind (before any lookup in the network)."""
    for field in ROAD_EDGE_FIELDS:
        if field in fields and not isinstance(fields[field], str):
            raise ValueError(f"{field} must be an edge id (a string), got {fields[field]!r}")
    for field in ("mainline", "non_mainline"):
        names = fields.get(field, ())
        if isinstance(names, str) or not isinstance(names, Sequence) or not all(isinstance(n, str) for n in names):
            raise ValueError(f"{field} must be a list of edge or lane ids (strings), got {names!r}")
    for field in (*POSITIVE_FIELDS, "acceleration_lane_length"):
        value = fields.get(field)
        if value is None and field not in POSITIVE_FIELDS:
            continue
        if field not in fields:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{field} must be a finite number of m or m/s, got {value!r}")
        if field in POSITIVE_FIELDS and not value > 0 or value < 0:
            raise ValueError(f"{field} must be > 0, got {value}")


def _require_edges(network: RoadNetwork, fields: Mapping[str, str], net_file) -> None:
    for field in ROAD_EDGE_FIELDS:
        if fields[field] not in network.edges:
            raise ValueError(
                f"{field} {fields[field]!r} is not an edge of {net_file}; its edges are {sorted(network.edges)}"
            )


def _expand_lanes(network: RoadNetwork, names: Sequence[str]) -> list[str]:
    """Edge ids stand for all their lanes; lane ids stand for themselves."""
    lanes = []
    for name in names:
        lanes += [name] if name in network.lane_edge else network.lanes_of(name)
    return lanes


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A highway scenario: a SUMO network plus its road roles and segment constants.

    Args:
        name: a readable name (used in logs and cache file names).
        kind: ``"onramp"`` (merging traffic enters at ``ramp_edge``), ``"offramp"``
            (exiting traffic leaves at ``ramp_edge``) or ``"roundabout"`` (traffic enters
            and leaves by the ``arms``).
        net_file: the SUMO network.
        mainline: edge or lane ids of the mainline (an edge id stands for all its lanes).
        non_mainline: edge or lane ids of the ramp side (ramp, acceleration lane).
        entry_edge: where mainline traffic is inserted, one flow per lane.
        exit_edge: where mainline traffic leaves.
        ramp_edge: where merging traffic starts (on-ramp) or exiting traffic ends (off-ramp);
            on a roundabout an entry road, the one ``ramp_length`` describes.
        segment_length: mainline length in metres (R_e's "highway length"; on a
            roundabout the circulating length).
        ramp_length: ramp length in metres (a state feature; on a roundabout the length
            of an entry road, where merging vehicles queue).
        congested_speed: the congested space-mean speed in m/s; R_e's threshold travel
            time is ``segment_length / congested_speed``.
        speed_limit: mainline speed limit in m/s (normalises the speed features).
        acceleration_lane_length: metres, on-ramps only (documentation).
        arms: roundabouts only: ``(entry edge, exit edge)`` per arm, in the order the
            circulating traffic passes them (see :mod:`~saint_torchrl.environment.roundabout`);
            ``entry_edge`` and ``exit_edge`` must be among them.

    Examples:
        >>> from saint_torchrl import Scenario
        >>> onramp = Scenario.load("onramp")
        >>> onramp.kind, onramp.segment_length, onramp.ramp_length
        ('onramp', 1500.0, 360.0)
        >>> sorted(onramp.lanes_by_role()[1])
        ['merge_0', 'ramp_0']
        >>> roundabout = Scenario.load("roundabout")  # the ring is the mainline, the arms are not
        >>> roundabout.lanes_by_role()[0], roundabout.arms[0]
        (['ring_en_0', 'ring_nw_0', 'ring_ws_0', 'ring_se_0'], ('in_e', 'out_e'))
    """

    name: str
    kind: str
    net_file: Path
    mainline: tuple[str, ...]
    non_mainline: tuple[str, ...]
    entry_edge: str
    exit_edge: str
    ramp_edge: str
    segment_length: float
    ramp_length: float
    congested_speed: float = 15.0
    speed_limit: float = 33.33
    acceleration_lane_length: float | None = None
    arms: tuple[tuple[str, str], ...] = ()
    network: RoadNetwork = dataclasses.field(default=None, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.kind, str) or self.kind not in SCENARIO_KINDS:
            raise ValueError(f"scenario kind must be one of {SCENARIO_KINDS}, got {self.kind!r}")
        if not Path(self.net_file).is_file():
            raise ValueError(f"net_file {str(self.net_file)!r} does not exist")
        _check_types({f.name: getattr(self, f.name) for f in dataclasses.fields(self)})
        if self.congested_speed >= self.speed_limit:
            raise ValueError(
                f"congested_speed must be below speed_limit ({self.speed_limit} m/s), got {self.congested_speed}"
            )
        network = self.network or RoadNetwork.read(self.net_file)
        object.__setattr__(self, "network", network)
        object.__setattr__(self, "mainline", tuple(self.mainline))
        object.__setattr__(self, "non_mainline", tuple(self.non_mainline))
        _require_edges(network, {f: getattr(self, f) for f in ROAD_EDGE_FIELDS}, self.net_file)
        known_edges = network.edges
        if not self.mainline:
            raise ValueError("mainline must name at least one edge or lane")
        for field in ("mainline", "non_mainline"):
            for name in getattr(self, field):
                if name not in known_edges and name not in network.lane_edge:
                    raise ValueError(
                        f"{field} names {name!r}, which is neither an edge nor a lane of "
                        f"{self.net_file}; its edges are {sorted(known_edges)}"
                    )
        overlap = set(self._expand(self.mainline)) & set(self._expand(self.non_mainline))
        if overlap:
            raise ValueError(f"lanes {sorted(overlap)} are both mainline and non_mainline")
        roads = {field: getattr(self, field) for field in ROAD_EDGE_FIELDS}
        object.__setattr__(self, "arms", check_arms(self.kind, self.arms, known_edges, roads))

    def _expand(self, names: Sequence[str]) -> list[str]:
        return _expand_lanes(self.network, names)

    @property
    def entry_lanes(self) -> int:
        """Number of lanes of the entry edge: one mainline flow is inserted on each."""
        return len(self.network.lanes_of(self.entry_edge))

    def lanes_by_role(self) -> tuple[list[str], list[str]]:
        """(mainline lanes, non-mainline lanes), normal lanes only."""
        return self._expand(self.mainline), self._expand(self.non_mainline)

    def lane_roles(self) -> dict[str, int]:
        """Lane id -> MAINLINE or NON_MAINLINE, junction-internal lanes included.

        An internal lane takes the role of the lane it continues, so a vehicle crossing
        a junction stays counted in its stream. Lanes not listed are OUTSIDE (absent).
        """
        mainline, non_mainline = self.lanes_by_role()
        roles = {lane: MAINLINE for lane in mainline}
        roles.update({lane: NON_MAINLINE for lane in non_mainline})
        for internal, origin in self.network.internal_from.items():
            if origin in roles:
                roles[internal] = roles[origin]
        return roles

    def role_lane_length_km(self) -> tuple[float, float]:
        """Total lane length (km) of the mainline and of the non-mainline (densities).

        Junction-internal lanes count with the role they inherit, as the vehicles on
        them do.
        """
        length = {**self.network.lane_length, **self.network.internal_length}
        totals = [0.0, 0.0]
        for lane, role in self.lane_roles().items():
            totals[role] += length.get(lane, 0.0)
        return totals[0] / 1000.0, totals[1] / 1000.0

    @classmethod
    def load(cls, name: str) -> Scenario:
        """Loads a catalogue scenario by name (see :func:`available_scenarios`)."""
        known = available_scenarios()
        if name not in known:
            raise ValueError(f"unknown scenario {name!r}; known scenarios are {known}")
        folder = catalogue_dir() / name
        metadata = folder / "scenario.toml"
        meta = _read_metadata(metadata)
        sources = meta["sources"]
        try:
            net_file = build_network(
                folder / sources["nodes"],
                folder / sources["edges"],
                folder / sources["connections"] if "connections" in sources else None,
                name=name,
            )
            return cls(
                name=meta.get("name", name),
                kind=meta["kind"],
                net_file=net_file,
                **meta["roads"],
                **meta["geometry"],
                **meta.get("traffic", {}),
            )
        except MalformedFileError:  # a source or the built network, named already
            raise
        except ValueError as error:  # the checks of a field: the metadata that gave it is what to fix
            raise MalformedFileError(f"{metadata} describes a scenario that does not check out: {error}") from error

    @classmethod
    def from_network(cls, net_file: str | Path, mapping: Mapping, *, name: str | None = None) -> Scenario:
        """A scenario on a user's own ``.net.xml``.

        Args:
            net_file: the network.
            mapping: ``kind``, ``mainline``, ``non_mainline``, ``entry_edge``,
                ``exit_edge``, ``ramp_edge`` (and ``arms`` for a roundabout); optionally ``segment_length`` (default:
                mainline lane length divided by the entry lanes), ``ramp_length``
                (default: the ramp edge's length), ``congested_speed`` (default 15 m/s),
                ``speed_limit`` and ``acceleration_lane_length``.
            name: defaults to the file name.
        """
        required = ("kind", "mainline", "non_mainline", "entry_edge", "exit_edge", "ramp_edge")
        missing = [key for key in required if key not in mapping]
        if missing:
            raise ValueError(f"mapping lacks {missing}; it needs {list(required)}")
        allowed = {f.name for f in dataclasses.fields(cls)} - {"name", "net_file", "network"}
        unknown = sorted(set(mapping) - allowed)
        if unknown:
            raise ValueError(f"mapping has unknown keys {unknown}; allowed are {sorted(allowed)}")
        if not Path(net_file).is_file():
            raise ValueError(f"net_file {str(net_file)!r} does not exist")
        _check_types(mapping)
        network = RoadNetwork.read(net_file)
        _require_edges(network, mapping, net_file)
        fields = dict(mapping)
        ramp_lanes = network.lanes_of(fields["ramp_edge"])
        fields.setdefault("ramp_length", network.lane_length[ramp_lanes[0]])
        if "segment_length" not in fields:
            # unknown names are reported by __post_init__ with the full list of edges
            known = [m for m in fields["mainline"] if m in network.edges or m in network.lane_edge]
            mainline = _expand_lanes(network, known)
            lanes = len(network.lanes_of(fields["entry_edge"]))
            fields["segment_length"] = sum(network.lane_length[lane] for lane in mainline) / lanes
        return cls(
            name=name or Path(net_file).stem.removesuffix(".net"), net_file=Path(net_file), network=network, **fields
        )

    @classmethod
    def from_plain_xml(
        cls,
        nodes: str | Path,
        edges: str | Path,
        connections: str | Path | None,
        mapping: Mapping,
        *,
        name: str = "custom",
    ) -> Scenario:
        """A scenario built by ``netconvert`` from the user's plain-XML sources."""
        net_file = build_network(nodes, edges, connections, name=name)
        return cls.from_network(net_file, mapping, name=name)


def _read_metadata(path: Path) -> dict:
    """A catalogue ``scenario.toml``, checked to hold the tables :meth:`Scenario.load` reads, of known keys.

    Raises:
        MalformedFileError: naming the file and what is wrong (not TOML, a table missing, an unknown key).
    """
    looks = describe_file(path)
    try:
        with open(path, "rb") as handle:
            meta = tomllib.load(handle)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise MalformedFileError(f"{path} {looks}, not valid TOML ({error}); {METADATA_REMEDY}") from error
    if looks == EMPTY:
        raise MalformedFileError(f"{path} {looks}; {METADATA_REMEDY}")
    missing = [key for key in ("kind", "sources", "roads", "geometry") if key not in meta]
    if missing:
        raise MalformedFileError(
            f"{path} lacks {', '.join(missing)} (it has {', '.join(meta) or 'nothing'}); {METADATA_REMEDY}"
        )
    fields = {field.name for field in dataclasses.fields(Scenario)} - {"name", "kind", "net_file", "network"}
    seen: set[str] = set()
    for table in ("sources", "roads", "geometry", "traffic"):
        entries = meta.get(table, {})
        if not isinstance(entries, dict):
            raise MalformedFileError(f"{path}: {table} must be a table ([{table}]), got {entries!r}")
        if table == "sources":
            files = [entries.get("nodes"), entries.get("edges"), entries.get("connections", "")]
            if not all(isinstance(file, str) for file in files) or set(entries) - set(PLAIN_XML_ROOTS):
                raise MalformedFileError(
                    f'{path}: [sources] names its plain-XML files as nodes = "...", edges = "..." and optionally '
                    f'connections = "..." (file names beside it), got {entries!r}'
                )
            continue
        unknown = sorted(set(entries) - fields)
        twice = sorted(seen & set(entries))
        if unknown or twice:
            problem = f"unknown keys {unknown}" if unknown else f"keys {twice} given in more than one table"
            raise MalformedFileError(f"{path}: [{table}] has {problem}; the keys are {sorted(fields)}")
        seen |= set(entries)
    needed = [
        field.name
        for field in dataclasses.fields(Scenario)
        if field.name in fields
        and field.default is dataclasses.MISSING
        and field.default_factory is dataclasses.MISSING
    ]
    if missing := [name for name in needed if name not in seen]:
        raise MalformedFileError(f"{path} lacks {', '.join(missing)} (in [roads] or [geometry]); {METADATA_REMEDY}")
    return meta
