"""``uavm-sitl campaign``: many cases of the paper's scenarios (and SITL missions) on Ray, one table, one figure.

A campaign file names what to fly, for how long, and over which parameters (a grid, random
samples, noise seeds); every case runs as a Ray task, on a local cluster of this machine's cores
or on the cluster at ``--address`` / ``RAY_ADDRESS``. See docs/campaigns.md.

One concept per module:

- :mod:`.document`        the YAML with the line of every key (CampaignFileError: file, line, reason)
- :mod:`.schema`          the JSON Schema (``campaign.schema.json``) and its faults as one line
- :mod:`.spec`            :func:`load_campaign`: the file checked, parameters through the registry
- :mod:`.cases`           the cases (grid x samples x seeds), their identity hash, the code version
- :mod:`.metrics_columns` the metric columns of the table (every key of metrics.json)
- :mod:`.execute`         one case flown on a worker: its row, never an exception
- :mod:`.sitl`            a SITL case: firmware-sim on free ports, a mission by uavm-gcs, the report
- :mod:`.runner`          Ray: the cluster, the tasks (retried when a worker or node dies), the results as they finish
- :mod:`.table`           results.csv (appended, synced) and results.parquet
- :mod:`.progress`        the progress bar: done, failed, rate, ETA
- :mod:`.figure`          campaign.png: the metrics over the parameters, where the PC acted
- :mod:`.command`         the ``campaign`` sub-command: :func:`register`

Importing this package imports none of Ray, pyarrow, matplotlib or the simulation (``uavm-sitl --help`` stays fast).
"""

from uavm_sitl.orchestration.campaign.command import register

__all__ = ["register"]
