"""sweep: grids of training runs (learners x seeds x demos x budgets), each a Ray task, and their table.

- :mod:`watchdemo.sweep.grid`: the learners and ablation variants, and the grid of tasks.
- :mod:`watchdemo.sweep.task`: one task: train a run, evaluate it in every setting (no Ray here).
- :mod:`watchdemo.sweep.store`: each finished task's result as JSON in the sweep folder.
- :mod:`watchdemo.sweep.table`: mean and spread over seeds, as JSON, Markdown and a plot.
- :mod:`watchdemo.sweep.engine`: runs the tasks on Ray, locally or on a cluster.
- :mod:`watchdemo.sweep.cli`: ``watchdemo sweep``.
"""
