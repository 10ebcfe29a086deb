"""Trainers: TRPO, the IATRPO curriculum, the MATRPO and independent baselines, the command line.

==========================  ===============================================================
module                      holds
==========================  ===============================================================
``trainers.trpo``           the TRPO maths: CG, Fisher-vector products, line search, GAE
``trainers.networks``       agent-stacked MLPs (one ``bmm`` for N agents), running norm
``trainers.algorithms``     the ``Algorithm`` interface and its three implementations, by name
``trainers.model_spec``     ``ModelSpec``: what a model is made of, as plain data
``trainers.models``         ``ActorCritic``: the torch model of every algorithm's spec
``trainers.rollout``        batched rollout collection on a ``BatchedMultiAgentEnv``
``trainers.update``         one TRPO iteration's learning step for all agents at once
``trainers.config``         ``TrainConfig``, its TOML sections, TOML files and ``--set`` overrides
``trainers.runfolder``      the run folder: config.toml, DONE, metrics.csv, model paths (no torch)
``trainers.checkpoints``    model files and training checkpoints (torch)
``trainers.run``            a training run: phases, metrics, checkpoints, resume, final policy
``trainers.api``            ``train(env, algo, seed, run_dir, overrides)``
``trainers.policy``         ``load_run`` -> ``LoadedRun`` with per-agent ``AgentPolicy``
``trainers.train_cli``      ``iamarl train``
==========================  ===============================================================
"""
