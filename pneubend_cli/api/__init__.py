"""The Python face of pneubend: what `import pneubend_cli` exports (see the package's `__init__`).

`configs` loads configs, `simulation` runs the twin in memory (`simulate`, `compare`),
`results` holds what they return and reads saved directories back (`load_run`),
`controller` is the cascade controller as an object for another control loop,
`studies` wraps identification, tuning and robustness studies and `study_results` holds
what they return, shaped as the run's result.
"""
