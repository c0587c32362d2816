"""Write data.rhodo.200 and data.chute.200: the first 200 atoms of the LAMMPS bench files.

``python excerpt.py BENCH_DIR`` where BENCH_DIR is ``share/lammps/bench`` of the ``lammps``
wheel (``pip download --no-deps lammps`` and unzip). The header keeps the box and the type
counts; Atoms and Velocities keep atoms 1..200 and Bonds the bonds among them (angles,
dihedrals, impropers and the coefficient sections are dropped). Atom lines are unchanged.
"""

import sys
from pathlib import Path

KEEP = 200


def sections(lines):
    out, name = {}, None
    for ln in lines:
        word = ln.split("#")[0].strip()
        if word and word[0].isalpha() and not word.split()[-1] in ("xhi", "yhi", "zhi", "types"):
            name = word
            out[name] = []
        elif name and word:
            out[name].append(ln)
    return out


def excerpt(src: Path, dst: Path) -> None:
    lines = src.read_text().split("\n")
    head = []
    for ln in lines[1:]:
        if ln.strip() and ln.split("#")[0].strip()[0].isalpha():
            break
        head.append(ln)
    sec = sections(lines)
    atoms = [ln for ln in sec["Atoms"] if int(ln.split()[0]) <= KEEP]
    out = [lines[0] + f" (first {KEEP} atoms, luxel tests/data/lammps/excerpt.py)", ""]
    bonds = [ln for ln in sec.get("Bonds", []) if all(int(a) <= KEEP for a in ln.split()[2:4])]
    for ln in head:
        f = ln.split()
        if len(f) >= 2 and f[0].isdigit() and f[1] in ("atoms", "bonds", "angles", "dihedrals", "impropers"):
            n = {"atoms": len(atoms), "bonds": len(bonds)}.get(f[1], 0)
            if n:
                out.append(f"{n} {f[1]}")
        elif not (len(f) >= 3 and f[0].isdigit() and f[1] in ("angle", "dihedral", "improper")):
            out.append(ln)
    for name in ("Masses", "Atoms", "Velocities", "Bonds"):
        rows = {"Atoms": atoms, "Bonds": bonds}.get(name) or [
            ln for ln in sec.get(name, []) if name == "Masses" or int(ln.split()[0]) <= KEEP]
        if rows:
            out += ["", name, ""] + rows
    dst.write_text("\n".join(out) + "\n")


if __name__ == "__main__":
    bench = Path(sys.argv[1])
    here = Path(__file__).parent
    for name in ("data.rhodo", "data.chute"):
        excerpt(bench / name, here / f"{name}.{KEEP}")
