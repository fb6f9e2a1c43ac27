/*
 * A stand-in for NI-DAQmx's libnidaqmx.so, backed by the pneubend rig emulator.
 *
 * It exports the DAQmx functions NI's `nidaqmx` Python package calls for the nidaqmx
 * backend (task creation and its attribute queries, analog voltage channels, sample
 * clock timing in hardware-timed single-point mode, start/stop/clear, single-sample
 * reads and writes, DAQmxWaitForNextSampleClock, the error strings) with DAQmx's
 * prototypes and error codes, so the package's own code runs against it unchanged.
 * Instead of driving a board, it reads and writes the voltages at the board's
 * connectors in the rig emulator's shared file (rig_shared.h), which the emulator
 * process (`pneubend emulate-rig --kind nidaqmx`) keeps up to date at real time from
 * the digital twin.
 *
 * The board lives here. Its sample clock starts with DAQmxStartTask and ticks every
 * 1/rate s against absolute deadlines on CLOCK_MONOTONIC, whatever the host does:
 * DAQmxWaitForNextSampleClock sleeps (clock_nanosleep, absolute) until the next tick
 * after the call, and sets isLate when a tick passed since the previous wait (the host
 * missed it) -- reported as an error (-209802), or as a warning (209802) once the task
 * converts late errors to warnings (DAQmxSetRealTimeConvLateErrsToWarn). Reads clip each connector voltage
 * to the channel's [min, max] and quantise it to 16 bits; writes clip and quantise
 * likewise and reach the connector when written (the emulator's next tick takes them,
 * as the board's next sample clock would). Physical channels are named as NI MAX names
 * them: Dev1/ai0, Dev1/ao0.
 *
 * Build: cc -O2 -shared -fPIC -Wl,-soname,$PWD/libnidaqmx.so -o libnidaqmx.so nidaqmx_emulator.c
 * (the package finds the library by its name on the loader's path, and loads it by its soname).
 */

#include "rig_shared.h"

#include <errno.h>
#include <stdarg.h>

typedef int32_t int32;
typedef uint32_t uInt32;
typedef uint64_t uInt64;
typedef uint32_t bool32;
typedef double float64;
typedef void *TaskHandle;

#define NI_MAX_TASKS 16
#define NI_TASK_NAME_LEN 64
#define NI_CHANNEL_NAME_LEN 64

/* DAQmx constants (NIDAQmx.h). */
#define DAQmx_Val_HWTimedSinglePoint 12522
#define DAQmx_Val_SampClk 10388
#define DAQmx_Val_OnDemand 10390
#define DAQmx_Val_Volts 10348
#define DAQmx_Task_Name 0x1276
#define DAQmx_Task_Channels 0x1273
#define DAQmx_Task_NumChans 0x2181
#define DAQmx_Task_NumDevices 0x29BA
#define DAQmx_Task_Complete 0x1274
#define DAQmx_Read_NumChans 0x217B
#define DAQmx_Read_ChannelsToRead 0x1823
#define DAQmx_Write_NumChans 0x217E
#define DAQmx_SampTimingType 0x1347
#define DAQmx_SampQuant_SampMode 0x1300
#define DAQmx_SampClk_Rate 0x1344
#define DAQmx_Sys_NIDAQMajorVersion 0x1272
#define DAQmx_Sys_NIDAQMinorVersion 0x1923
#define DAQmx_Sys_NIDAQUpdateVersion 0x2F22

/* The driver version this library answers with (the package checks it when it loads the library). */
#define EMULATED_MAJOR_VERSION 25
#define EMULATED_MINOR_VERSION 5

/* DAQmx error and warning codes (NIDAQmx.h), the subset this library can return. */
#define DAQmxErrorInvalidTask (-200088)
#define DAQmxErrorDuplicateTask (-200089)
#define DAQmxErrorInvalidDeviceID (-200220)
#define DAQmxErrorPhysicalChanDoesNotExist (-200170)
#define DAQmxErrorInvalidPhysChanName (-201237)
#define DAQmxErrorDevCannotBeAccessed (-201003)
#define DAQmxErrorOperationTimedOut (-200474)
#define DAQmxErrorWaitForNextSampClkNotSupported (-200863)
#define DAQmxErrorWaitForNextSampClkDetectedMissedSampClk (-209802)
#define DAQmxWarningWaitForNextSampClkDetectedMissedSampClk 209802
#define DAQmxErrorAttributeNotSupportedInTaskContext (-200452)
#define DAQmxErrorBufferTooSmallForString (-200228)
#define DAQmxErrorInvalidAODataWrite (-200561)
#define DAQmxErrorSamplesNotYetAvailable (-200284)
#define DAQmxErrorNullPtr (-200604)
#define DAQmxErrorTooManyChans (-200156)
#define DAQmxErrorInvalidNumSampsToRead (-200096)
#define DAQmxErrorInvalidTimingType (-200300)

typedef struct {
    int device;
    int index;
    int output;
    double min_v;
    double max_v;
    char name[NI_CHANNEL_NAME_LEN];
} ni_channel;

typedef struct {
    int in_use;
    char name[NI_TASK_NAME_LEN];
    int channels;
    ni_channel channel[RIG_MAX_CHANNELS];
    int hardware_timed; /* sample clock in hardware-timed single-point mode */
    double rate_hz;
    int running;
    int64_t start_ns;
    int64_t last_clock; /* the latest sample clock the host waited for (0: the start) */
    int late_is_warning;
} ni_task;

static ni_task tasks[NI_MAX_TASKS];
static __thread char last_error[512];

static int32 fail(int32 code, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    vsnprintf(last_error, sizeof last_error, format, args);
    va_end(args);
    return code;
}

static ni_task *lookup(TaskHandle handle)
{
    intptr_t index = (intptr_t)handle - 1;
    if (index < 0 || index >= NI_MAX_TASKS || !tasks[index].in_use)
        return NULL;
    return &tasks[index];
}

static int64_t period_ns(const ni_task *task)
{
    return (int64_t)nearbyint(1e9 / task->rate_hz);
}

/* ---- tasks ------------------------------------------------------------------ */

int32 DAQmxCreateTask(const char taskName[], TaskHandle *taskHandle)
{
    if (taskHandle == NULL)
        return fail(DAQmxErrorNullPtr, "DAQmxCreateTask: taskHandle is NULL");
    for (int i = 0; i < NI_MAX_TASKS; i++)
        if (tasks[i].in_use && taskName && *taskName && strcmp(tasks[i].name, taskName) == 0)
            return fail(DAQmxErrorDuplicateTask, "Task name %s is already in use", taskName);
    for (int i = 0; i < NI_MAX_TASKS; i++) {
        if (!tasks[i].in_use) {
            memset(&tasks[i], 0, sizeof tasks[i]);
            tasks[i].in_use = 1;
            if (taskName && *taskName)
                snprintf(tasks[i].name, NI_TASK_NAME_LEN, "%s", taskName);
            else
                snprintf(tasks[i].name, NI_TASK_NAME_LEN, "_unnamedTask<%d>", i);
            *taskHandle = (TaskHandle)(intptr_t)(i + 1);
            return 0;
        }
    }
    return fail(DAQmxErrorInvalidTask, "DAQmxCreateTask: no more tasks (the emulated driver holds %d)", NI_MAX_TASKS);
}

int32 DAQmxStartTask(TaskHandle taskHandle)
{
    ni_task *task = lookup(taskHandle);
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    int remapped;
    if (client_rig(&remapped) == NULL)
        return fail(DAQmxErrorDevCannotBeAccessed, "Device cannot be accessed: the rig emulator is not running "
                    "(start it with pneubend emulate-rig --kind nidaqmx, and give both the same PNEUBEND_RIG_SHM)");
    task->running = 1;
    task->start_ns = monotonic_ns();
    task->last_clock = 0;
    return 0;
}

int32 DAQmxStopTask(TaskHandle taskHandle)
{
    ni_task *task = lookup(taskHandle);
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    task->running = 0;
    return 0;
}

int32 DAQmxClearTask(TaskHandle taskHandle)
{
    ni_task *task = lookup(taskHandle);
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    memset(task, 0, sizeof *task); /* outputs keep their last voltage, as a board's do */
    return 0;
}

int32 DAQmxIsTaskDone(TaskHandle taskHandle, bool32 *isTaskDone)
{
    ni_task *task = lookup(taskHandle);
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    if (isTaskDone)
        *isTaskDone = !task->running;
    return 0;
}

/* ---- channels --------------------------------------------------------------- */

/* "Dev1/ai3" -> the board named Dev1 on the rig, input 3. */
static int32 add_channel(ni_task *task, const char *physical, const char *assigned, int output, double min_v,
                         double max_v)
{
    int remapped;
    if (physical == NULL)
        return fail(DAQmxErrorNullPtr, "physicalChannel is NULL");
    if (task->channels >= RIG_MAX_CHANNELS)
        return fail(DAQmxErrorTooManyChans, "Too many channels in the task");
    const char *slash = strchr(physical, '/');
    const char *prefix = output ? "ao" : "ai";
    char *end;
    if (slash == NULL || strncmp(slash + 1, prefix, 2) != 0)
        return fail(DAQmxErrorInvalidPhysChanName, "Physical channel name %s is invalid for an analog %s channel "
                    "(expected Dev1/%s0, ...)", physical, output ? "output" : "input", prefix);
    long index = strtol(slash + 3, &end, 10);
    if (end == slash + 3 || *end != '\0' || index < 0)
        return fail(DAQmxErrorInvalidPhysChanName, "Physical channel name %s is invalid", physical);
    if (client_rig(&remapped) == NULL)
        return fail(DAQmxErrorDevCannotBeAccessed, "Device cannot be accessed: the rig emulator is not running "
                    "(start it with pneubend emulate-rig --kind nidaqmx, and give both the same PNEUBEND_RIG_SHM)");
    char device_name[RIG_NAME_LEN];
    snprintf(device_name, sizeof device_name, "%.*s", (int)(slash - physical), physical);
    int device = find_device(device_name);
    if (device < 0)
        return fail(DAQmxErrorInvalidDeviceID, "Device identifier is invalid: no device %s on the rig emulator",
                    device_name);
    rig_device *board = &client_shared->devices[device];
    if (index >= (output ? board->ao_channels : board->ai_channels))
        return fail(DAQmxErrorPhysicalChanDoesNotExist, "Physical channel specified does not exist on this device: %s",
                    physical);
    if (!(min_v < max_v))
        return fail(DAQmxErrorInvalidAODataWrite, "minVal must be below maxVal for %s", physical);
    ni_channel *channel = &task->channel[task->channels++];
    *channel = (ni_channel){device, (int)index, output, min_v, max_v, ""};
    snprintf(channel->name, NI_CHANNEL_NAME_LEN, "%s", assigned && *assigned ? assigned : physical);
    return 0;
}

int32 DAQmxCreateAIVoltageChan(TaskHandle taskHandle, const char physicalChannel[], const char nameToAssignToChannel[],
                               int32 terminalConfig, float64 minVal, float64 maxVal, int32 units,
                               const char customScaleName[])
{
    ni_task *task = lookup(taskHandle);
    (void)terminalConfig, (void)units, (void)customScaleName;
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    return add_channel(task, physicalChannel, nameToAssignToChannel, 0, minVal, maxVal);
}

int32 DAQmxCreateAOVoltageChan(TaskHandle taskHandle, const char physicalChannel[], const char nameToAssignToChannel[],
                               float64 minVal, float64 maxVal, int32 units, const char customScaleName[])
{
    ni_task *task = lookup(taskHandle);
    (void)units, (void)customScaleName;
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    return add_channel(task, physicalChannel, nameToAssignToChannel, 1, minVal, maxVal);
}

/* ---- timing ----------------------------------------------------------------- */

int32 DAQmxCfgSampClkTiming(TaskHandle taskHandle, const char source[], float64 rate, int32 activeEdge,
                            int32 sampleMode, uInt64 sampsPerChanToAcquire)
{
    ni_task *task = lookup(taskHandle);
    (void)source, (void)activeEdge, (void)sampsPerChanToAcquire;
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    if (!(rate > 0 && rate <= 100000))
        return fail(DAQmxErrorInvalidTimingType, "Sample clock rate %g Hz is outside what the emulated board "
                    "supports (0 to 100 kHz)", rate);
    if (sampleMode != DAQmx_Val_HWTimedSinglePoint)
        return fail(DAQmxErrorInvalidTimingType, "The emulated board supports hardware-timed single-point sample "
                    "mode only (DAQmx_Val_HWTimedSinglePoint)");
    task->hardware_timed = 1;
    task->rate_hz = rate;
    return 0;
}

int32 DAQmxSetRealTimeConvLateErrsToWarn(TaskHandle taskHandle, bool32 data)
{
    ni_task *task = lookup(taskHandle);
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    task->late_is_warning = data != 0;
    return 0;
}

int32 DAQmxWaitForNextSampleClock(TaskHandle taskHandle, float64 timeout, bool32 *isLate)
{
    ni_task *task = lookup(taskHandle);
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    if (!task->hardware_timed || !task->running)
        return fail(DAQmxErrorWaitForNextSampClkNotSupported, "Wait For Next Sample Clock needs a running task in "
                    "hardware-timed single-point mode");
    if (isLate)
        *isLate = 0;
    int64_t period = period_ns(task);
    int64_t now = monotonic_ns();
    int64_t occurred = (now - task->start_ns) / period; /* sample clocks since the start */
    int late = occurred > task->last_clock;            /* one passed since the last wait: the host missed it */
    int64_t due = task->start_ns + (occurred + 1) * period;
    if (timeout >= 0 && due - now > (int64_t)(timeout * 1e9))
        return fail(DAQmxErrorOperationTimedOut, "Wait For Next Sample Clock timed out after %g s", timeout);
    struct timespec until = {(time_t)(due / 1000000000LL), (long)(due % 1000000000LL)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &until, NULL) == EINTR)
        ;
    task->last_clock = occurred + 1;
    if (isLate)
        *isLate = late;
    if (client_shared == NULL || !rig_alive())
        return fail(DAQmxErrorDevCannotBeAccessed, "Device cannot be accessed: the rig emulator stopped responding");
    if (late)
        return task->late_is_warning ? DAQmxWarningWaitForNextSampClkDetectedMissedSampClk
                                     : fail(DAQmxErrorWaitForNextSampClkDetectedMissedSampClk, "Wait For Next "
                                            "Sample Clock detected one or more missed sample clocks since the last call");
    return 0;
}

/* ---- reads and writes ------------------------------------------------------- */

static int32 read_task(ni_task *task, float64 *values, uInt32 size)
{
    if (values == NULL)
        return fail(DAQmxErrorNullPtr, "readArray is NULL");
    if (size < (uInt32)task->channels)
        return fail(DAQmxErrorInvalidNumSampsToRead, "The read array holds %u values, the task has %d channels",
                    size, task->channels);
    if (client_shared == NULL || !rig_alive())
        return fail(DAQmxErrorDevCannotBeAccessed, "Device cannot be accessed: the rig emulator stopped responding");
    for (int i = 0; i < task->channels; i++) {
        ni_channel *channel = &task->channel[i];
        float volts;
        if (channel->output || block_read(&client_shared->devices[channel->device].ai, &volts, channel->index, 1,
                                          NULL, NULL) != 0)
            return fail(DAQmxErrorSamplesNotYetAvailable, "Some or all of the samples requested have not yet been "
                        "acquired (the rig emulator's board did not answer)");
        values[i] = quantise_16bit(volts, channel->min_v, channel->max_v);
    }
    return 0;
}

int32 DAQmxReadAnalogF64(TaskHandle taskHandle, int32 numSampsPerChan, float64 timeout, bool32 fillMode,
                         float64 readArray[], uInt32 arraySizeInSamps, int32 *sampsPerChanRead, bool32 *reserved)
{
    ni_task *task = lookup(taskHandle);
    (void)timeout, (void)fillMode, (void)reserved;
    if (sampsPerChanRead)
        *sampsPerChanRead = 0;
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    if (numSampsPerChan != 1 && numSampsPerChan != -1)
        return fail(DAQmxErrorInvalidNumSampsToRead, "In hardware-timed single-point mode a read takes one sample "
                    "per channel, not %d", numSampsPerChan);
    int32 code = read_task(task, readArray, arraySizeInSamps);
    if (code == 0 && sampsPerChanRead)
        *sampsPerChanRead = 1;
    return code;
}

int32 DAQmxReadAnalogScalarF64(TaskHandle taskHandle, float64 timeout, float64 *value, bool32 *reserved)
{
    ni_task *task = lookup(taskHandle);
    (void)timeout, (void)reserved;
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    return read_task(task, value, 1);
}

static int32 write_task(ni_task *task, const float64 *values, int count)
{
    if (values == NULL)
        return fail(DAQmxErrorNullPtr, "writeArray is NULL");
    if (count != task->channels)
        return fail(DAQmxErrorInvalidAODataWrite, "%d values written to a task of %d channels", count, task->channels);
    if (client_shared == NULL || !rig_alive())
        return fail(DAQmxErrorDevCannotBeAccessed, "Device cannot be accessed: the rig emulator stopped responding");
    for (int i = 0; i < count; i++) {
        ni_channel *channel = &task->channel[i];
        if (!channel->output)
            return fail(DAQmxErrorInvalidAODataWrite, "%s is not an output channel", channel->name);
        if (!(values[i] >= channel->min_v && values[i] <= channel->max_v)) /* NaN too */
            return fail(DAQmxErrorInvalidAODataWrite, "Attempted writing analog data that is too large or too "
                        "small: %g V on %s, whose range is [%g, %g] V", values[i], channel->name, channel->min_v,
                        channel->max_v);
    }
    for (int i = 0; i < count; i++) {
        ni_channel *channel = &task->channel[i];
        float volts = quantise_16bit(values[i], channel->min_v, channel->max_v);
        block_write(&client_shared->devices[channel->device].ao, &volts, channel->index, 1, monotonic_ns());
    }
    return 0;
}

int32 DAQmxWriteAnalogF64(TaskHandle taskHandle, int32 numSampsPerChan, bool32 autoStart, float64 timeout,
                          bool32 dataLayout, const float64 writeArray[], int32 *sampsPerChanWritten, bool32 *reserved)
{
    ni_task *task = lookup(taskHandle);
    (void)autoStart, (void)timeout, (void)dataLayout, (void)reserved;
    if (sampsPerChanWritten)
        *sampsPerChanWritten = 0;
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    if (numSampsPerChan != 1)
        return fail(DAQmxErrorInvalidAODataWrite, "In hardware-timed single-point mode a write takes one sample per "
                    "channel, not %d", numSampsPerChan);
    int32 code = write_task(task, writeArray, task->channels);
    if (code == 0 && sampsPerChanWritten)
        *sampsPerChanWritten = 1;
    return code;
}

int32 DAQmxWriteAnalogScalarF64(TaskHandle taskHandle, bool32 autoStart, float64 timeout, float64 value,
                                bool32 *reserved)
{
    ni_task *task = lookup(taskHandle);
    (void)autoStart, (void)timeout, (void)reserved;
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    return write_task(task, &value, 1);
}

/* ---- attributes ------------------------------------------------------------- */

int32 DAQmxGetSystemInfoAttribute(int32 attribute, void *value, ...)
{
    if (value == NULL)
        return fail(DAQmxErrorNullPtr, "value is NULL");
    switch (attribute) {
    case DAQmx_Sys_NIDAQMajorVersion: *(uInt32 *)value = EMULATED_MAJOR_VERSION; return 0;
    case DAQmx_Sys_NIDAQMinorVersion: *(uInt32 *)value = EMULATED_MINOR_VERSION; return 0;
    case DAQmx_Sys_NIDAQUpdateVersion: *(uInt32 *)value = 0; return 0;
    default:
        return fail(DAQmxErrorAttributeNotSupportedInTaskContext, "System attribute 0x%X is not supported by the "
                    "emulated driver", (unsigned)attribute);
    }
}

static int32 string_attribute(const char *text, char *value, uInt32 size)
{
    uInt32 needed = (uInt32)strlen(text) + 1;
    if (size == 0)
        return (int32)needed; /* the size to ask for */
    if (value == NULL)
        return fail(DAQmxErrorNullPtr, "value is NULL");
    if (size < needed)
        return fail(DAQmxErrorBufferTooSmallForString, "Buffer is too small to fit the string");
    memcpy(value, text, needed);
    return 0;
}

int32 DAQmxGetTaskAttribute(TaskHandle taskHandle, int32 attribute, void *value, ...)
{
    ni_task *task = lookup(taskHandle);
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    va_list args;
    va_start(args, value);
    uInt32 size = attribute == DAQmx_Task_Name || attribute == DAQmx_Task_Channels ? va_arg(args, uInt32) : 0;
    va_end(args);
    char names[RIG_MAX_CHANNELS * (NI_CHANNEL_NAME_LEN + 2)] = "";
    switch (attribute) {
    case DAQmx_Task_Name:
        return string_attribute(task->name, value, size);
    case DAQmx_Task_Channels:
        for (int i = 0; i < task->channels; i++) {
            if (i)
                strcat(names, ", ");
            strcat(names, task->channel[i].name);
        }
        return string_attribute(names, value, size);
    case DAQmx_Task_NumChans:
        *(uInt32 *)value = (uInt32)task->channels;
        return 0;
    case DAQmx_Task_NumDevices:
        *(uInt32 *)value = task->channels ? 1 : 0;
        return 0;
    case DAQmx_Task_Complete:
        *(bool32 *)value = !task->running;
        return 0;
    default:
        return fail(DAQmxErrorAttributeNotSupportedInTaskContext, "Task attribute 0x%X is not supported by the "
                    "emulated driver", (unsigned)attribute);
    }
}

static int32 channel_count_attribute(TaskHandle taskHandle, int32 attribute, int32 wanted, void *value)
{
    ni_task *task = lookup(taskHandle);
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    if (attribute != wanted)
        return fail(DAQmxErrorAttributeNotSupportedInTaskContext, "Attribute 0x%X is not supported by the emulated "
                    "driver", (unsigned)attribute);
    *(uInt32 *)value = (uInt32)task->channels;
    return 0;
}

int32 DAQmxGetReadAttribute(TaskHandle taskHandle, int32 attribute, void *value, ...)
{
    if (attribute == DAQmx_Read_ChannelsToRead) { /* all of the task's */
        va_list args;
        va_start(args, value);
        uInt32 size = va_arg(args, uInt32);
        va_end(args);
        return DAQmxGetTaskAttribute(taskHandle, DAQmx_Task_Channels, value, size);
    }
    return channel_count_attribute(taskHandle, attribute, DAQmx_Read_NumChans, value);
}

int32 DAQmxGetWriteAttribute(TaskHandle taskHandle, int32 attribute, void *value, ...)
{
    return channel_count_attribute(taskHandle, attribute, DAQmx_Write_NumChans, value);
}

int32 DAQmxGetTimingAttribute(TaskHandle taskHandle, int32 attribute, void *value, ...)
{
    ni_task *task = lookup(taskHandle);
    if (task == NULL)
        return fail(DAQmxErrorInvalidTask, "Task specified is invalid or does not exist.");
    switch (attribute) {
    case DAQmx_SampTimingType:
        *(int32 *)value = task->hardware_timed ? DAQmx_Val_SampClk : DAQmx_Val_OnDemand;
        return 0;
    case DAQmx_SampQuant_SampMode:
        *(int32 *)value = DAQmx_Val_HWTimedSinglePoint;
        return 0;
    case DAQmx_SampClk_Rate:
        *(float64 *)value = task->rate_hz;
        return 0;
    default:
        return fail(DAQmxErrorAttributeNotSupportedInTaskContext, "Timing attribute 0x%X is not supported by the "
                    "emulated driver", (unsigned)attribute);
    }
}

/* ---- errors ----------------------------------------------------------------- */

int32 DAQmxGetErrorString(int32 errorCode, char errorString[], uInt32 bufferSize)
{
    const char *text;
    switch (errorCode) {
    case 0: text = "No error"; break;
    case DAQmxWarningWaitForNextSampClkDetectedMissedSampClk:
        text = "Wait For Next Sample Clock detected one or more missed sample clocks since the last call";
        break;
    default: text = last_error[0] ? last_error : "Unknown error code"; break;
    }
    return string_attribute(text, errorString, bufferSize);
}

int32 DAQmxGetExtendedErrorInfo(char errorString[], uInt32 bufferSize)
{
    return string_attribute(last_error, errorString, bufferSize);
}
