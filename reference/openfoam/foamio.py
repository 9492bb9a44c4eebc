"""Minimal readers for OpenFOAM ASCII output (standard library only)."""
import os
import re


def time_dirs(case):
    """Numeric time folders of a case, sorted by value (as (value, name))."""
    out = []
    for name in os.listdir(case):
        try:
            v = float(name)
        except ValueError:
            continue
        if os.path.isdir(os.path.join(case, name)):
            out.append((v, name))
    return sorted(out)


def _strip_comments(text):
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return re.sub(r"//[^\n]*", "", text)


def read_internal_field(path, ncells=None):
    """internalField of a volScalarField / volVectorField file as a list of
    floats or of 3-tuples."""
    with open(path) as f:
        text = _strip_comments(f.read())
    m = re.search(r"internalField\s+uniform\s+([^;]+);", text)
    if m:
        val = m.group(1).strip()
        if val.startswith("("):
            v = tuple(float(x) for x in val.strip("()").split())
        else:
            v = float(val)
        if ncells is None:
            raise ValueError("uniform field needs ncells")
        return [v] * ncells
    m = re.search(r"internalField\s+nonuniform\s+List<(\w+)>\s*(\d+)\s*\(", text)
    if not m:
        raise ValueError("no internalField in " + path)
    kind, n = m.group(1), int(m.group(2))
    body = text[m.end():]
    if kind == "scalar":
        toks = body.split(None, n)
        vals = [float(t) for t in toks[:n]]
    elif kind == "vector":
        nums = re.findall(r"\(([^()]*)\)", body[: body.find("boundaryField")])
        vals = [tuple(float(x) for x in s.split()) for s in nums[:n]]
    else:
        raise ValueError("unsupported type " + kind)
    if len(vals) != n:
        raise ValueError("short field in " + path)
    return vals


def read_dat(path):
    """A functionObject .dat file: list of rows of floats (comments skipped)."""
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            rows.append([float(x) for x in line.split()])
    return rows


def parse_solver_log(path, complete=True):
    """Per time step: time, ExecutionTime, ClockTime, and a list of
    (solver, field, iterations, initial residual) for each linear solve."""
    steps = []
    cur = None
    t_re = re.compile(r"^Time = (\S+)")
    s_re = re.compile(r"^(\w+):\s+Solving for (\w+), Initial residual = (\S+), "
                      r"Final residual = (\S+), No Iterations (\d+)")
    e_re = re.compile(r"^ExecutionTime = (\S+) s\s+ClockTime = (\S+) s")
    c_re = re.compile(r"^Courant Number mean: (\S+) max: (\S+)")
    with open(path) as f:
        for line in f:
            m = t_re.match(line)
            if m:
                cur = {"t": float(m.group(1)), "solves": []}
                steps.append(cur)
                continue
            if cur is None:
                continue
            m = s_re.match(line)
            if m:
                cur["solves"].append((m.group(1), m.group(2), int(m.group(5)),
                                      float(m.group(3)), float(m.group(4))))
                continue
            m = c_re.match(line)
            if m:
                cur["co_max"] = float(m.group(2))
                continue
            m = e_re.match(line)
            if m:
                cur["exec"] = float(m.group(1))
                cur["clock"] = float(m.group(2))
                cur = None
    if complete and steps and "exec" in steps[0]:
        steps = [s for s in steps if "exec" in s]  # drop a step cut off at the end
    return steps


def build_line(path):
    with open(path) as f:
        for line in f:
            if line.startswith("Build"):
                return line.split(":", 1)[1].strip()
    return ""


def run_start(path):
    """'Date' and 'Time' from a solver log header."""
    d = t = ""
    with open(path) as f:
        for k, line in enumerate(f):
            if line.startswith("Date "):
                d = line.split(":", 1)[1].strip()
            elif line.startswith("Time ") and ":" in line and not d == "" and not t:
                t = line.split(":", 1)[1].strip()
            if k > 60:
                break
    return (d + " " + t).strip()
