"""Road networks: plain-XML sources built by ``netconvert`` (cached by content) and ``.net.xml`` read.

:func:`build_network` turns ``.nod.xml`` / ``.edg.xml`` (/ ``.con.xml``) sources into a network,
once per content and SUMO release (:func:`network_cache_dir`); :class:`RoadNetwork` is what the
environment reads of a network: its lanes, their lengths and the junction-internal links.
:mod:`saint_torchrl.environment.scenarios` puts a scenario's metadata on top.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import logging
import math
import os
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from saint_torchrl.environment.malformed import MalformedFileError, describe_file
from saint_torchrl.environment.sumo import find_sumo_binary

__all__ = ["NETCONVERT_OPTIONS", "PLAIN_XML_ROOTS", "RoadNetwork", "build_network", "network_cache_dir"]

logger = logging.getLogger(__name__)

# Options are part of the cache key: changing them rebuilds every cached network.
NETCONVERT_OPTIONS = ("--no-turnarounds", "true", "--offset.disable-normalization", "true")
PLAIN_XML_ROOTS = ("nodes", "edges", "connections")  # the root element of each plain-XML source, in order
DEFAULT_LANE_WIDTH = 3.2  # m, SUMO's lane width where a network gives none
NETWORK_REMEDY = "pass a .net.xml written by netconvert (or plain-XML sources to Scenario.from_plain_xml)"


def network_cache_dir() -> Path:
    """Where :func:`build_network` caches built networks: ``$SAINT_TORCHRL_CACHE/networks``, else
    ``~/.cache/saint_torchrl/networks``.

    Examples:
        >>> network_cache_dir().name
        'networks'
    """
    override = os.environ.get("SAINT_TORCHRL_CACHE")
    root = Path(override) if override else Path.home() / ".cache" / "saint_torchrl"
    return root / "networks"


@functools.lru_cache(maxsize=8)
def _netconvert_version(netconvert: str, mtime_ns: int, size: int) -> tuple[str, ...]:
    """The first line of ``netconvert --version``, asked once per binary (a new binary is a new key).

    Asking costs a process start (~0.15 s), which every env construction paid before.
    """
    return tuple(
        subprocess.run([netconvert, "--version"], capture_output=True, text=True, check=False).stdout.splitlines()[:1]
    )


def build_network(
    nodes: str | Path,
    edges: str | Path,
    connections: str | Path | None = None,
    *,
    name: str = "network",
    cache_dir: str | Path | None = None,
) -> Path:
    """Builds a ``.net.xml`` with ``netconvert`` from plain-XML sources, cached by content.

    The cache key hashes the source files, the netconvert options and the netconvert
    version, so an edited source or a new SUMO rebuilds. The file is written to a
    temporary name and renamed, so concurrent workers never read a half-written net.

    Args:
        nodes: the ``.nod.xml`` file.
        edges: the ``.edg.xml`` file.
        connections: the ``.con.xml`` file, optional.
        name: a readable prefix for the cached file name.
        cache_dir: where to keep built networks (default ``~/.cache/saint_torchrl/networks``,
            or ``$SAINT_TORCHRL_CACHE/networks``).

    Returns:
        The path of the built network.
    """
    sources = [Path(p) for p in (nodes, edges, connections) if p is not None]
    for path in sources:
        if not path.is_file():
            raise ValueError(f"network source {str(path)!r} does not exist")
    netconvert = find_sumo_binary("netconvert")
    binary = Path(netconvert).stat()
    version = _netconvert_version(netconvert, binary.st_mtime_ns, binary.st_size)
    digest = hashlib.sha256()
    for part in (*version, *NETCONVERT_OPTIONS):
        digest.update(part.encode())
    for path in sources:
        digest.update(path.read_bytes())
    target_dir = Path(cache_dir) if cache_dir is not None else network_cache_dir()
    target = target_dir / f"{name}-{digest.hexdigest()[:16]}.net.xml"
    if target.is_file():
        return target
    for path, root in zip(sources, PLAIN_XML_ROOTS):  # a cached build's sources were fine: checked on a miss only
        _check_plain_xml(path, root)
    target_dir.mkdir(parents=True, exist_ok=True)
    command = [netconvert, "--node-files", str(sources[0]), "--edge-files", str(sources[1])]
    if connections is not None:
        command += ["--connection-files", str(sources[2])]
    fd, tmp = tempfile.mkstemp(dir=target_dir, suffix=".net.xml.tmp")
    os.close(fd)
    try:
        result = subprocess.run(
            [*command, *NETCONVERT_OPTIONS, "--output-file", tmp],
            capture_output=True,
            text=True,
            check=False,
        )
        if result.returncode != 0:
            lines = result.stderr.strip().splitlines()
            errors = [line for line in lines if line.startswith("Error")] or lines[:1]
            raise MalformedFileError(
                f"netconvert could not build {name!r} from {', '.join(map(str, sources))}: "
                f"{'; '.join(errors[:3]) or f'exit status {result.returncode}'}"
            )
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    logger.info("built network %s", target)
    return target


def _check_plain_xml(path: Path, root: str) -> None:
    """A plain-XML source that is no XML, or another source's kind, named before netconvert sees it."""
    try:
        found = ET.parse(path).getroot().tag
    except ET.ParseError as error:
        raise MalformedFileError(
            f"{path} {describe_file(path)}, not well-formed plain-XML {root} for netconvert ({error}); "
            f"pass a SUMO <{root}> file (envs/onramp/ has examples)"
        ) from error
    if found == "net":
        raise MalformedFileError(f"{path} is a SUMO network, not plain-XML {root}: pass it to Scenario.from_network")
    if found in PLAIN_XML_ROOTS and found != root:
        raise MalformedFileError(f"{path} holds plain-XML {found} where the {root} belong: check the order of files")


@dataclasses.dataclass(frozen=True)
class RoadNetwork:
    """What the environment needs to know of a ``.net.xml``: its lanes and internal links.

    Attributes:
        lane_edge: normal lane id -> its edge id.
        lane_length: normal lane id -> length in metres.
        internal_from: internal (junction) lane id -> the normal lane it continues.
        internal_length: internal lane id -> length in metres.
        lane_shape: every lane id (normal and internal) -> its centre line, ``((x, y), ...)`` in
            network metres, as netconvert wrote it (what a drawing of the network needs).
        lane_width: every lane id -> its width in metres (SUMO's 3.2 where the file gives none).
        edge_nodes: normal edge id -> (from node, to node), the road graph.
    """

    lane_edge: dict[str, str]
    lane_length: dict[str, float]
    internal_from: dict[str, str]
    internal_length: dict[str, float] = dataclasses.field(default_factory=dict)
    lane_shape: dict[str, tuple[tuple[float, float], ...]] = dataclasses.field(default_factory=dict)
    lane_width: dict[str, float] = dataclasses.field(default_factory=dict)
    edge_nodes: dict[str, tuple[str, str]] = dataclasses.field(default_factory=dict)

    @classmethod
    def read(cls, net_file: str | Path) -> RoadNetwork:
        """The lanes of a ``.net.xml``; :class:`MalformedFileError` naming the file when it is not a network."""
        lane_edge, lane_length, internal_from, internal_length, edge_nodes = {}, {}, {}, {}, {}
        lane_shape, lane_width = {}, {}
        element = None
        try:
            for _, element in ET.iterparse(str(net_file)):
                if element.tag == "edge":
                    for lane in element.iter("lane"):
                        lane_id = _lane_id(lane, net_file)
                        lane_shape[lane_id] = _lane_shape(lane)
                        lane_width[lane_id] = _lane_width(lane)
                if element.tag == "edge" and element.get("function") == "internal":
                    for lane in element.iter("lane"):
                        internal_length[_lane_id(lane, net_file)] = _lane_length(lane, net_file)
                elif element.tag == "edge":
                    edge_nodes[element.get("id")] = (element.get("from", ""), element.get("to", ""))
                    for lane in element.iter("lane"):
                        lane_id = _lane_id(lane, net_file)
                        lane_edge[lane_id], lane_length[lane_id] = element.get("id"), _lane_length(lane, net_file)
                elif element.tag == "connection" and element.get("via"):
                    origin = f"{element.get('from')}_{element.get('fromLane')}"
                    internal_from[element.get("via")] = origin
                if element.tag in ("edge", "connection"):
                    element.clear()
        except ET.ParseError as error:
            raise MalformedFileError(
                f"{net_file} {describe_file(net_file)}, not a well-formed SUMO network ({error}); {NETWORK_REMEDY}"
            ) from error
        root = element.tag if element is not None else None  # iterparse ends with the root element
        if root != "net":
            what = f"is plain-XML {root}" if root in PLAIN_XML_ROOTS else f"is an XML file of <{root}>"
            raise MalformedFileError(f"{net_file} {what}, not a SUMO network (<net>); {NETWORK_REMEDY}")
        if not lane_edge:
            raise MalformedFileError(f"{net_file} is a SUMO network without a single lane; {NETWORK_REMEDY}")
        return cls(
            lane_edge,
            lane_length,
            internal_from,
            internal_length,
            lane_shape=lane_shape,
            lane_width=lane_width,
            edge_nodes=edge_nodes,
        )

    @property
    def edges(self) -> set[str]:
        return set(self.lane_edge.values())

    def lanes_of(self, edge: str) -> list[str]:
        return sorted(
            (lane for lane, e in self.lane_edge.items() if e == edge), key=lambda lane: int(lane.rsplit("_", 1)[1])
        )


def _lane_id(lane: ET.Element, net_file: str | Path) -> str:
    lane_id = lane.get("id")
    # lanes_of sorts a lane by the index after its edge's id: <edge>_<index>
    if not lane_id or not lane_id.rpartition("_")[2].isdigit():
        raise MalformedFileError(f"{net_file} is a SUMO network with a lane id {lane_id!r}; {NETWORK_REMEDY}")
    return lane_id


def _lane_shape(lane: ET.Element) -> tuple[tuple[float, float], ...]:
    """A lane's ``shape`` attribute as points; a point that does not parse is left out (the drawing only)."""
    points = []
    for pair in lane.get("shape", "").split():
        try:
            x, y = pair.split(",")[:2]
            points.append((float(x), float(y)))
        except ValueError:
            continue
    return tuple(points)


def _lane_width(lane: ET.Element) -> float:
    """A lane's width in m; SUMO's default where the file gives none (or none that parses: the drawing only)."""
    try:
        width = float(lane.get("width", DEFAULT_LANE_WIDTH))
    except ValueError:
        return DEFAULT_LANE_WIDTH
    return width if math.isfinite(width) and width > 0 else DEFAULT_LANE_WIDTH


def _lane_length(lane: ET.Element, net_file: str | Path) -> float:
    try:
        length = float(lane.get("length", "nan"))
    except ValueError:
        length = math.nan
    if not math.isfinite(length) or length < 0:
        raise MalformedFileError(
            f"{net_file} is a SUMO network whose lane {lane.get('id')!r} has length {lane.get('length')!r}, "
            f"not metres; {NETWORK_REMEDY}"
        )
    return length
