"""Training and evaluation loops, configs, optimiser and schedule, checkpoints, DDP, logging."""

import logging as _logging


class _DropFxTracingNotice(_logging.Filter):
    """Drops torch's "is_fx_tracing will return true ..." notice: spconv asks is_fx_tracing on every
    sparse conv, the notice is meant for torch.export users, and it lands in the middle of
    the training progress bar of every model command."""

    def filter(self, record: _logging.LogRecord) -> bool:
        return "is_fx_tracing" not in str(record.msg)


_logging.getLogger("torch.fx._symbolic_trace").addFilter(_DropFxTracingNotice())
