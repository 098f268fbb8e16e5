"""MCAP logging of episodes (JSON channels with JSON Schemas, Foxglove-ready) and reading back.

Example::

    from usvauv_mj.logging import McapLogger, read_log

    with McapLogger("run.mcap", env, metadata={"seed": 0}) as log:
        ts = env.reset(); log.log_reset()
        while not ts.last():
            ts = env.step(policy(ts)); log.log_step()
    run = read_log("run.mcap")          # tolerant of a truncated file
"""

from usvauv_mj.logging.mcap_log import LogConfig, McapLogger
from usvauv_mj.logging.reader import LogError, RunLog, read_log, validate_log
from usvauv_mj.logging.schemas import ALL_SCHEMAS, TOPICS

__all__ = ["LogConfig", "McapLogger", "LogError", "RunLog", "read_log", "validate_log",
           "ALL_SCHEMAS", "TOPICS"]
