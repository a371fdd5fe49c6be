#!/usr/bin/env python3
"""Write constant/parcels for the packedBed case: a fixed bed of static parcels.

Parcel centres are uniformly random (seeded, reproducible) in the bed box;
the number of parcels gives the requested mean solid fraction.  Parcels may
overlap: they are static point sources of solid volume for the CFD side.
Format, one parcel per line (SI units):

    id x y z vx vy vz radius Np density

Python standard library only.
"""
import argparse
import math
import random


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="constant/parcels")
    ap.add_argument("--box", type=float, nargs=6,
                    default=[0.0, 0.0, 0.010, 0.008, 0.008, 0.040],
                    metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
                    help="bed region [m]")
    ap.add_argument("--solid-fraction", type=float, default=0.55)
    ap.add_argument("--diameter", type=float, default=300e-6, help="[m]")
    ap.add_argument("--np", type=float, default=1.0,
                    help="physical particles per parcel")
    ap.add_argument("--density", type=float, default=2500.0, help="[kg/m^3]")
    ap.add_argument("--seed", type=int, default=15485863)
    a = ap.parse_args()

    if not 0.0 < a.solid_fraction < 1.0:
        ap.error(f"--solid-fraction {a.solid_fraction} not in (0, 1)")
    if a.diameter <= 0 or a.np <= 0 or a.density <= 0:
        ap.error("--diameter, --np and --density must be > 0")
    x0, y0, z0, x1, y1, z1 = a.box
    if not (x1 > x0 and y1 > y0 and z1 > z0):
        ap.error(f"--box {a.box} is empty")

    r = 0.5 * a.diameter
    vParcel = a.np * 4.0 / 3.0 * math.pi * r**3
    vBed = (x1 - x0) * (y1 - y0) * (z1 - z0)
    n = round(a.solid_fraction * vBed / vParcel)

    rng = random.Random(a.seed)
    with open(a.out, "w") as f:
        f.write("# packedBed parcels: id x y z vx vy vz radius Np density\n")
        f.write(f"# box {x0} {y0} {z0} {x1} {y1} {z1} solidFraction "
                f"{n * vParcel / vBed:.6f} seed {a.seed}\n")
        for i in range(n):
            x = rng.uniform(x0, x1)
            y = rng.uniform(y0, y1)
            z = rng.uniform(z0, z1)
            f.write(f"{i} {x:.9e} {y:.9e} {z:.9e} 0 0 0 {r:.9e} {a.np:g} "
                    f"{a.density:g}\n")
    print(f"wrote {n} parcels to {a.out} (solid fraction {n * vParcel / vBed:.4f})")


if __name__ == "__main__":
    main()
