"""The evaluation protocol: every policy meets the same seeds and noise draws, scored with CIs.

``acorn eval`` (a command of the ROS package) over these modules:

- :mod:`~acorn.evaluation.plan`: seeds S..S+N-1 for every (policy, noise); tasks = batches of
  consecutive seeds of one condition; the output folder's layout.
- :mod:`~acorn.evaluation.resume`: what is finished is decided by the bags, read with
  :func:`acorn.bag.read_episode_records`; half-written bags are moved aside and redone.
- :mod:`~acorn.evaluation.worker`: what a task is given and hands back; the ROS package's task
  runner runs it on the launcher's stack (four node processes, own ROS domain, the monitor
  recording one bag per episode).
- :mod:`~acorn.evaluation.backends`: local worker processes, or Ray tasks (``--backend ray``).
  Bags of Ray tasks: written straight into ``--out`` when the task's machine sees it (it reads
  the driver's token file there: a shared filesystem, or the same machine), otherwise returned
  through Ray as tar bytes and unpacked by the driver (``--ray-transfer auto``, the default).
  Either way the driver reads every bag back before it counts the episode.
- :mod:`~acorn.evaluation.sweep`: the driver; :mod:`~acorn.evaluation.report`: Table I with
  Wilson / bootstrap intervals (:mod:`~acorn.evaluation.statistics`), JSON, CSV, plots, command,
  machine (:mod:`~acorn.evaluation.machine`), throughput.
- the ROS package's stack profiler (``acorn bench stack``): where a lockstep episode's time goes, node by node.
"""
