# Every experiment below, each from its own file at the chosen size, into <out_dir>/<name>:
#   python recipes/evaluate.py experiment=all              # full size (hours on 2 cores)
#   python recipes/evaluate.py experiment=all size=smoke   # minutes
experiments: [hardware, abrupt, gaits, sweeps, identification]
