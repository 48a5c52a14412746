"""Scale-out: fleets of vehicles, hyperparameter sweeps and parallel rollouts, on Ray.

    executor.py   where tasks run: serially in this process, or on Ray (embedded or a cluster)
    batch.py      one optimize / place / evaluate task per vehicle, results.csv + results.json
    coverage.py   a large vehicle's coverage cache cast as chunks of candidates over the workers
    sweep.py      Ray Tune + Optuna TPE + ASHA over the DDPG's hyperparameters
    rollouts.py   ``train --workers N``: Ray actors compute rewards while the learner updates

We schedule nothing ourselves: Ray places tasks, retries those whose worker died, and Tune runs
the trials. Imports of ``ray`` stay inside the functions that need them.
"""
