"""Trainers: TRPO, the IATRPO curriculum, the MATRPO and independent baselines, the command line.

==========================  ===============================================================
module                      holds
==========================  ===============================================================
``trainers.trpo``           the TRPO maths: CG, Fisher-vector products, line search, GAE
``trainers.networks``       agent-stacked MLPs (one ``bmm`` for N agents), running norm
``trainers.models``         the actor-critic of every algorithm (IATRPO SA / SA + MA, ...)
``trainers.rollout``        batched rollout collection on a ``BatchedMultiAgentEnv``
``trainers.update``         one TRPO iteration's learning step for all agents at once
``trainers.config``         ``TrainConfig``, TOML files and ``--set`` overrides
``trainers.run``            run folders: phases, metrics, checkpoints, resume, final policy
``trainers.api``            ``train(env, algo, seed, run_dir, overrides)``
``trainers.policy``         ``load_run`` -> ``LoadedRun`` with per-agent ``AgentPolicy``
``trainers.quick_eval``     a small success-rate check of a finished run
``trainers.train_cli``      ``iamarl train``
``trainers.evaluation``     the paper's evaluation protocol (``iamarl evaluate``, ...)
==========================  ===============================================================
"""
