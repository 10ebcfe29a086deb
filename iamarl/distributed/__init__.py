"""Scale-out on Ray: the ``reproduce --backend ray`` pool, ``iamarl sweep`` on Ray Tune, the sweep file.

Ray is an optional extra (``pip install -e ".[ray]"``). Nothing here imports it at module
level except :mod:`iamarl.distributed.tune_runner`, which only ``iamarl sweep`` loads; the
sweep file parser (:mod:`iamarl.distributed.sweepfile`) and the address check
(:mod:`iamarl.distributed.address`) work without it.
"""
