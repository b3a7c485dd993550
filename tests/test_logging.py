"""What every importer's logger shows: the text as the message argument, escaped, no call traces
unless asked for by name (issue 7 part 4)."""

from ctypes import c_void_p

from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
    fmi2OK,
)
from fmpy.fmi1 import FMICallException

BAD_CATEGORY = "log%s%d#1#"


def set_debug_logging_status(slave, on, categories):
    try:
        slave.setDebugLogging(on, categories)
        return fmi2OK
    except FMICallException as e:
        return e.status


def test_a_logger_that_reads_only_the_message_pointer_sees_the_text(adaptive):
    # ctypes cannot receive a variadic call: this callback reads the five fixed arguments and
    # nothing else, as FMI.jl's does. Without fmpy's formatting proxy it sees `message` as sent.
    seen = []

    def raw_logger(env, instance, status, category, message):
        seen.append((status, category.decode(), message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(raw_logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = c_void_p(None)
    slave = FMU2Slave(
        guid=adaptive.md.guid, modelIdentifier=adaptive.model_id,
        unzipDirectory=str(adaptive.unzipdir), instanceName="raw",
    )  # fmt: skip
    slave.instantiate(callbacks=callbacks, loggingOn=True)
    try:
        assert set_debug_logging_status(slave, True, [BAD_CATEGORY]) == fmi2Error
    finally:
        slave.freeInstance()
    # The text itself, with `%` and `#` doubled: never a bare "%s" in place of the reason.
    assert seen == [
        (
            fmi2Error,
            "logStatusError",
            'fmi2SetDebugLogging: unknown log category "log%%s%%d##1##"',
        )
    ]


def test_a_printf_style_logger_shows_the_percent_signs(adaptive, make_slave, log):
    # fmpy's proxy formats the message printf-style: `%%` comes out as `%` (it leaves `##`).
    slave = make_slave(adaptive, log)
    assert set_debug_logging_status(slave, True, [BAD_CATEGORY]) == fmi2Error
    messages = [r.message for r in log.find(fmi2Error)]
    assert messages == ['fmi2SetDebugLogging: unknown log category "log%s%d##1##"'], log.dump()


def test_logging_on_logs_statuses_but_no_call_traces(adaptive, make_slave, log):
    slave = make_slave(adaptive, log, logging_on=True)
    adaptive.initialize(slave)
    for k in range(100):
        slave.doStep(k * 1e-4, 1e-4)
    assert log.records == [], log.dump()
    # Traces only when `logCalls` is named.
    slave.setDebugLogging(True, ["logCalls"])
    slave.doStep(100 * 1e-4, 1e-4)
    traces = [(r.category, r.message) for r in log.records]
    assert traces == [("logCalls", "fmi2DoStep")], log.dump()
    slave.setDebugLogging(False, ["logCalls"])
    log.clear()
    slave.doStep(101 * 1e-4, 1e-4)
    assert log.records == [], log.dump()
