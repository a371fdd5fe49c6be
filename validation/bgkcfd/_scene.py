"""A closed set of parcels, written as LIGGGHTS commands with exact per-atom data."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# IDs of the fix property/atom instances that hold the per-parcel data
PROPERTY_FIX_IDS = {"parcelCount": "pc", "solidMass": "ms", "filmMass": "mf", "filmTemp": "tf"}


def _fmt(x: float) -> str:
    return repr(float(x))


@dataclass
class ParcelScene:
    """Parcels in a box, with the per-parcel data of ``fix bgk/collision``.

    Parameters
    ----------
    box_lo, box_hi
        Corners of the simulation box (m).
    positions, velocities
        Arrays of shape (N, 3).
    parcel_count, solid_mass
        N_p and M_s, shape (N,).
    film_mass
        M_f,i, shape (N, NS); NS = 0 for dry parcels.
    film_temp
        T_f, shape (N,), or None for isothermal scenes.
    periodic
        Periodic box in all directions (else fixed walls).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> scene = ParcelScene.random(rng, n=100, box=0.01, nspecies=1)
    >>> scene.nspecies
    1
    """

    box_lo: tuple[float, float, float]
    box_hi: tuple[float, float, float]
    positions: np.ndarray
    velocities: np.ndarray
    parcel_count: np.ndarray
    solid_mass: np.ndarray
    film_mass: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    film_temp: np.ndarray | None = None
    periodic: bool = True

    @property
    def n(self) -> int:
        return len(self.positions)

    @property
    def nspecies(self) -> int:
        return 0 if self.film_mass.size == 0 else self.film_mass.shape[1]

    @classmethod
    def random(
        cls,
        rng: np.random.Generator,
        *,
        n: int,
        box: float,
        nspecies: int = 0,
        thermal: bool = False,
        solid_density: float = 2500.0,
        radius: float = 1e-4,
        max_count: int = 10,
        wet_share: float = 0.5,
    ) -> "ParcelScene":
        """Random parcels in a cube of side ``box``: random N_p in 1..max_count,
        velocities in [-1, 1] m/s, films on a share ``wet_share`` of parcels."""
        solid = np.full(n, solid_density * 4.0 / 3.0 * np.pi * radius**3)
        film = np.zeros((n, nspecies))
        if nspecies:
            wet = rng.random(n) < wet_share
            film[wet] = rng.random((wet.sum(), nspecies)) * solid[wet, None] * 0.3
        return cls(
            box_lo=(0.0, 0.0, 0.0),
            box_hi=(box, box, box),
            positions=rng.random((n, 3)) * box,
            velocities=rng.uniform(-1.0, 1.0, (n, 3)),
            parcel_count=rng.integers(1, max_count + 1, n).astype(float),
            solid_mass=solid,
            film_mass=film,
            film_temp=(300.0 + 60.0 * rng.random(n)) if thermal else None,
        )

    def _atomfile(self, directory: Path, name: str, values: np.ndarray) -> str:
        path = directory / f"atom_{name}.txt"
        with open(path, "w") as f:
            f.write(f"# {name}\n{self.n}\n")
            for i, v in enumerate(values):
                f.write(f"{i + 1} {_fmt(v)}\n")
        return f"variable a_{name} atomfile {path.name}\n"

    def commands(self, directory: str | os.PathLike[str]) -> str:
        """LIGGGHTS commands that build the box and the parcels with their data.

        Per-atom values go to files in ``directory`` (read with atomfile
        variables, so they are exact). After these commands come the fix
        bgk/collision line, integrators and runs.
        """
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        lo, hi = self.box_lo, self.box_hi
        side = min(h - l for l, h in zip(lo, hi))
        skin = 0.1 * side
        b = "p p p" if self.periodic else "f f f"
        out = [
            "atom_style granular",
            f"atom_modify map array sort 1000 {_fmt(skin)}",
            f"boundary {b}",
            "newton off",
            "communicate single vel yes",
            "units si",
            "region box block " + " ".join(_fmt(v) for pair in zip(lo, hi) for v in pair) + " units box",
            "create_box 1 box",
            f"neighbor {_fmt(skin)} bin",
            "neigh_modify delay 0",
            "pair_style none",
        ]
        out += [f"create_atoms 1 single {_fmt(x)} {_fmt(y)} {_fmt(z)} units box" for x, y, z in self.positions]
        out.append("set group all diameter 0.0002 density 2500")
        out.append(f"fix pc all property/atom parcelCount scalar yes no no 1")
        out.append(f"fix ms all property/atom solidMass scalar yes no no 0")
        ns = self.nspecies
        if ns == 1:
            out.append("fix mf all property/atom filmMass scalar yes no no 0")
        elif ns > 1:
            out.append("fix mf all property/atom filmMass vector yes no no" + " 0" * ns)
        if self.film_temp is not None:
            out.append("fix tf all property/atom filmTemp scalar yes no no 300")
        out.append("run 0")
        text = "\n".join(out) + "\n"
        for name, values in [
            ("vx", self.velocities[:, 0]),
            ("vy", self.velocities[:, 1]),
            ("vz", self.velocities[:, 2]),
            ("np", self.parcel_count),
            ("ms", self.solid_mass),
        ]:
            text += self._atomfile(d, name, values)
        text += "set group all vx v_a_vx vy v_a_vy vz v_a_vz\n"
        text += "set group all property/atom parcelCount v_a_np\n"
        text += "set group all property/atom solidMass v_a_ms\n"
        if self.film_temp is not None:
            text += self._atomfile(d, "tf", self.film_temp)
            text += "set group all property/atom filmTemp v_a_tf\n"
        if ns == 1:
            text += self._atomfile(d, "mf", self.film_mass[:, 0])
            text += "set group all property/atom filmMass v_a_mf\n"
        elif ns > 1:
            # fix property/atom vectors take no variables (but 3-vectors): one line per parcel
            for i, row in enumerate(self.film_mass):
                text += f"set atom {i + 1} property/atom filmMass {' '.join(_fmt(v) for v in row)}\n"
        return text


def dump_commands(
    dump_id: str, every: int, path: str, columns: list[str], *, group: str = "all"
) -> str:
    """``dump custom`` with full double precision, sorted by id."""
    fmt = " ".join("%d" if c in ("id", "type") else "%.17g" for c in columns)
    return (
        f"dump {dump_id} {group} custom {every} {path} {' '.join(columns)}\n"
        f'dump_modify {dump_id} sort id format "{fmt}"\n'
    )


def property_columns(nspecies: int, thermal: bool) -> list[str]:
    """Dump columns of the per-parcel data: N_p, M_s, M_f,i, T_f."""
    cols = ["f_pc", "f_ms"]
    if nspecies == 1:
        cols.append("f_mf")
    else:
        cols += [f"f_mf[{k + 1}]" for k in range(nspecies)]
    if thermal:
        cols.append("f_tf")
    return cols
