#!/usr/bin/env python3
"""Choose a checked-in corpus of tens of files for one fuzz target.

    T=sweep_csv; mkdir -p /tmp/m
    target/x86_64-unknown-linux-gnu/release/$T -merge=1 -merge_control_file=/tmp/ctl /tmp/m corpus/$T
    python3 cover.py /tmp/ctl 60 > keep.txt

reads the control file libFuzzer's merge leaves (each input's covered edges, its `COV`
lines) and prints, greedily, the input that adds the most edges not yet covered (the smaller
on a tie), until none adds any or `cap` are chosen; stderr says how many edges they keep.
A plain `-merge=1` keeps every input with a feature of its own, hundreds of files here.
"""
import os
import sys

ctl, cap = sys.argv[1], int(sys.argv[2])
lines = open(ctl).read().splitlines()
n = int(lines[0])
files = lines[2 : 2 + n]
cov = {}
for line in lines[2 + n :]:
    if line.startswith("COV "):
        parts = line.split()
        cov[int(parts[1])] = set(parts[2:])
every = set().union(*cov.values()) if cov else set()
picked, covered = [], set()
while len(picked) < cap and cov:
    best = max(cov, key=lambda i: (len(cov[i] - covered), -os.path.getsize(files[i])))
    if not cov[best] - covered:
        break
    picked.append(best)
    covered |= cov[best]
print(f"{len(picked)} of {n} files cover {len(covered)} of {len(every)} edges", file=sys.stderr)
for i in picked:
    print(files[i])
