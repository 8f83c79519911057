"""A Dask cluster on Slurm for `omni-humanoid sweep --executor dask` (a sketch: untested).

This machine has no Slurm, so this file is not run by the tests; it follows the
dask-jobqueue documentation. Install dask-jobqueue beside requirements-distributed.lock
on the cluster's login node, where the package is installed on a shared file system
(every worker must import omni_humanoid and start its nodes). Then:

    python examples/dask_slurm_cluster.py --jobs 8 --cores 16   # prints tcp://HOST:PORT
    omni-humanoid sweep --executor dask --scheduler tcp://HOST:PORT --routes 200 --out DIR

Each Slurm job is one worker with ``--cores`` threads that holds ``--cores`` runs at once
(the ``runs`` resource each sweep task takes one of: one run per core). The runs use DDS
on each node's loopback only, so no port is opened between the nodes for ROS; the Dask
scheduler and workers talk over the cluster's network as Dask always does.
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    from dask_jobqueue import SLURMCluster

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=4, help="Slurm jobs (workers)")
    parser.add_argument("--cores", type=int, default=16, help="cores per job")
    parser.add_argument("--memory", default="32GB", help="memory per job")
    parser.add_argument("--walltime", default="04:00:00", help="per job")
    parser.add_argument("--queue", default=None, help="the Slurm partition")
    args = parser.parse_args()
    cluster = SLURMCluster(
        cores=args.cores, processes=1, memory=args.memory, walltime=args.walltime,
        queue=args.queue,
        # One run per core: every task of a sweep takes one unit of "runs".
        worker_extra_args=["--resources", f"runs={args.cores}"])
    cluster.scale(jobs=args.jobs)
    print(cluster.scheduler_address, flush=True)
    try:
        while True:
            time.sleep(60)
    except KeyboardInterrupt:
        cluster.close()


if __name__ == "__main__":
    main()
