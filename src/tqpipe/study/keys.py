"""Names of estimate products: ``{mode}_{modulation}_{channel}_{band}[_dwsbias]`` as a :class:`Key`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Key:
    mode: str
    modulation: str
    channel: str
    band: str
    bias: bool = False

    @classmethod
    def parse(cls, stem: str, channels: list[str], bands: list[str]) -> "Key":
        """``single_off_C3_14_hf[_dwsbias]`` -> Key (channel and band names may hold '_')."""
        bias = stem.endswith("_dwsbias")
        if bias:
            stem = stem[: -len("_dwsbias")]
        mode, modulation, rest = stem.split("_", 2)
        for band in sorted(bands, key=len, reverse=True):
            if rest.endswith("_" + band):
                channel = rest[: -len(band) - 1]
                if channel in channels:
                    return cls(mode, modulation, channel, band, bias)
        raise ValueError(f"cannot parse estimate name {stem!r}")


def channel_links(channel: str, attrs: Mapping[str, Any] | None = None) -> int | None:
    """Link count of a channel family: the catalogue's count carried by the estimate product
    (``channel_links`` attribute of a search-found channel such as ``S16a``), else from a
    paper name (``C28_16`` -> 16), else None."""
    if attrs is not None and "channel_links" in attrs:
        return int(attrs["channel_links"])
    tail = channel.rsplit("_", 1)[-1]
    return int(tail) if tail.isdigit() and channel[0] == "C" else None
