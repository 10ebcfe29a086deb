"""The application layer: the ``iamarl`` command and the workflows that join trainer, hosts and evaluation.

It is the only package that imports the trainer, the hosts and the evaluation together
(see ``docs/architecture.md``); nothing below it imports it back.

Modules:
    cli            the ``iamarl`` parser (``python -m iamarl``), subcommands from the modules below
    evaluate_cli   ``iamarl evaluate`` and ``iamarl reproduce``
    reproduce      the whole experimental section: train (parallel, resumable), evaluate, report
    sumo_eval_cli  ``iamarl sumo-eval``: a run's final policies in SUMO traffic
"""
