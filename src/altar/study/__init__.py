"""`altar study`: many randomized missions from a distribution file (simulation.md, "Studies").

Pure: distribution (the file format), sampler (draw i of (seed, i)), tomlfile (a draw as a
scenario file), summary (the report). Shell: runner (backends), report (the --out files).
"""

#: The documented study seed: `altar study`'s default, `make bench` and the `make test` gate
#: (docs/study.md, docs/precision.md).
STUDY_SEED = 12
