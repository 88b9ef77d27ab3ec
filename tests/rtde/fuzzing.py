"""A seeded mutator of RTDE byte streams, shared by the codec fuzz test and its benchmark."""

from __future__ import annotations

import itertools
import random
import struct
from collections.abc import Iterator, Sequence


def split_packages(stream: bytes) -> list[bytes]:
    """The whole packages at the start of ``stream`` (size, type, payload), framed by hand."""
    packages, offset = [], 0
    while offset + 3 <= len(stream):
        size = struct.unpack_from(">H", stream, offset)[0]
        if size < 3 or offset + size > len(stream):
            break
        packages.append(stream[offset : offset + size])
        offset += size
    return packages


def mutate(packages: Sequence[bytes], rng: random.Random) -> bytes:
    """One mutation of a session, as a hostile or broken client would send it."""
    out = list(packages)
    for _ in range(rng.randint(1, 4)):
        if not out:
            break
        i = rng.randrange(len(out))
        package = bytearray(out[i])
        op = rng.randrange(8)
        if op == 0 and len(package) > 3:  # flip a byte of the payload
            package[rng.randrange(3, len(package))] ^= 1 << rng.randrange(8)
        elif op == 1:  # a wrong size field
            struct.pack_into(
                ">H", package, 0, rng.choice([0, 1, 2, 3, len(package) + 1, rng.randrange(65536)])
            )
        elif op == 2:  # another type
            package[2] = rng.choice(b"VvOISPUMX\x00\xff")
        elif op == 3 and len(package) > 4:  # a shorter payload, size field kept consistent
            package = package[: rng.randrange(3, len(package))]
            struct.pack_into(">H", package, 0, len(package))
        elif op == 4:  # random bytes appended to the payload
            package += rng.randbytes(rng.randrange(1, 64))
            struct.pack_into(">H", package, 0, len(package))
        elif op == 5:  # duplicated
            out.insert(i, bytes(package))
        elif op == 6:  # dropped
            del out[i]
            continue
        else:  # swapped with another
            j = rng.randrange(len(out))
            out[i], out[j] = out[j], bytes(package)
            continue
        out[i] = bytes(package)
    return b"".join(out)


def chunks(stream: bytes, rng: random.Random) -> list[bytes]:
    """``stream`` cut at random places, as TCP may deliver it."""
    cuts = sorted(rng.randrange(len(stream) + 1) for _ in range(rng.randrange(0, 6)))
    edges = [0, *cuts, len(stream)]
    return [stream[a:b] for a, b in itertools.pairwise(edges) if b > a]


def fuzz_streams(sessions: Sequence[bytes], rng: random.Random) -> Iterator[tuple[bytes, list[bytes]]]:
    """Endless (mutated stream, its chunks), from the captured ``sessions``."""
    split = [split_packages(s) for s in sessions]
    split = [p for p in split if p]
    while True:
        stream = mutate(rng.choice(split), rng)
        yield stream, chunks(stream, rng)
