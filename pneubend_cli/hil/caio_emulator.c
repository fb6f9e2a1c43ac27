/*
 * A stand-in for CONTEC's libcaio.so, backed by the pneubend rig emulator.
 *
 * It exports the CAIO functions the daq backend calls (AioInit, AioExit,
 * AioResetDevice, AioSetAiRangeAll, AioSetAoRangeAll, AioSingleAiEx, AioMultiAiEx,
 * AioSingleAoEx, AioMultiAoEx, AioGetErrorString) with CAIO's prototypes and error
 * codes, so the backend runs against it unchanged: real ctypes calls, real pacing,
 * real safety paths. Instead of driving boards, it reads and writes the voltages at
 * the boards' connectors in the rig emulator's shared file (rig_shared.h), which the
 * emulator process (`pneubend emulate-rig`) keeps up to date at real time from the
 * digital twin.
 *
 * The board itself lives here: each read clips the connector voltage to the
 * input range and quantises it to 16 bits; each write clips and quantises to the
 * output range. The analog world (valve, chamber, sensors) lives in the emulator.
 *
 * Build: cc -O2 -shared -fPIC -o libcaio-emulator.so caio_emulator.c
 */

#include "rig_shared.h"

#define RIG_MAX_HANDLES 16


/* CAIO range codes (caio.h). */
#define PM10 0
#define PM5 1
#define PM25 2
#define PM125 3
#define P10 50
#define P5 51
#define P25 53
#define P125 54

/* CAIO error codes (caio.h), the subset this library can return. */
#define AIOM_ERR_DEVICE_NAME 10000
#define AIOM_ERR_INVALID_ID 10001
#define AIOM_ERR_CREATE_FILE 10003
#define AIOM_ERR_PTR_DEVICE_NAME 10007
#define AIOM_ERR_PTR_ID 10101
#define AIOM_ERR_PTR_ERR_STR 10180
#define AIOM_ERR_AI_RANGE 11060
#define AIOM_ERR_AI_CHANNEL 11420
#define AIOM_ERR_PTR_AI_DATA 11421
#define AIOM_ERR_AO_CHANNEL 13000
#define AIOM_ERR_AO_CHANNELS 13020
#define AIOM_ERR_PTR_AO_DATA 13021
#define AIOM_ERR_AO_RANGE 13120
#define AIOM_ERR_NOT_SUPPORTED 20001
#define AIOM_ERR_AI_DEVICE_RANGE 21060
#define AIOM_ERR_AI_DEVICE_CHANNEL 21420
#define AIOM_ERR_AO_DEVICE_CHANNEL 23000
#define AIOM_ERR_DA_ERROR 23001
#define AIOM_ERR_AO_DEVICE_RANGE 23120
#define AIOM_ERR_TIMEOUT 28004

typedef struct {
    int in_use;
    int device;
    short ai_range;
    short ao_range;
} rig_handle;

static int range_limits(short range, double *low, double *high)
{
    switch (range) {
    case PM10: *low = -10.0; *high = 10.0; return 0;
    case PM5: *low = -5.0; *high = 5.0; return 0;
    case PM25: *low = -2.5; *high = 2.5; return 0;
    case PM125: *low = -1.25; *high = 1.25; return 0;
    case P10: *low = 0.0; *high = 10.0; return 0;
    case P5: *low = 0.0; *high = 5.0; return 0;
    case P25: *low = 0.0; *high = 2.5; return 0;
    case P125: *low = 0.0; *high = 1.25; return 0;
    default: return -1;
    }
}

/* What a 16-bit converter over `range` makes of `volts`: clipped, then the nearest code. */
static float convert_16bit(double volts, short range)
{
    double low, high;
    range_limits(range, &low, &high);
    return quantise_16bit(volts, low, high);
}

/* ---- the CAIO side: what the daq backend calls ------------------------------ */

static rig_handle handles[RIG_MAX_HANDLES];

static rig_handle *lookup(short id)
{
    if (id < 0 || id >= RIG_MAX_HANDLES || !handles[id].in_use || client_shared == NULL)
        return NULL;
    return &handles[id];
}

long AioInit(char *DeviceName, short *Id)
{
    if (DeviceName == NULL)
        return AIOM_ERR_PTR_DEVICE_NAME;
    if (Id == NULL)
        return AIOM_ERR_PTR_ID;
    int remapped;
    rig_shared *rig = client_rig(&remapped);
    if (remapped) /* the emulator stopped (and may have restarted on a new file): handles to it are void */
        memset(handles, 0, sizeof handles);
    if (rig == NULL)
        return AIOM_ERR_CREATE_FILE;
    int device = find_device(DeviceName);
    if (device < 0)
        return AIOM_ERR_DEVICE_NAME;
    for (short id = 0; id < RIG_MAX_HANDLES; id++) {
        if (!handles[id].in_use) {
            handles[id] = (rig_handle){1, device, PM10, PM10};
            *Id = id;
            return 0;
        }
    }
    return AIOM_ERR_CREATE_FILE;
}

long AioExit(short Id)
{
    rig_handle *handle = lookup(Id);
    if (handle == NULL)
        return AIOM_ERR_INVALID_ID;
    handle->in_use = 0;
    return 0;
}

long AioResetDevice(short Id)
{
    rig_handle *handle = lookup(Id);
    if (handle == NULL)
        return AIOM_ERR_INVALID_ID;
    handle->ai_range = PM10; /* the ranges return to their defaults; outputs keep their voltage */
    handle->ao_range = PM10;
    return 0;
}

long AioSetAiRangeAll(short Id, short AiRange)
{
    rig_handle *handle = lookup(Id);
    double low, high;
    if (handle == NULL)
        return AIOM_ERR_INVALID_ID;
    if (!(client_shared->devices[handle->device].kinds & KIND_AI))
        return AIOM_ERR_NOT_SUPPORTED;
    if (range_limits(AiRange, &low, &high) != 0)
        return AiRange >= 0 && AiRange <= 150 ? AIOM_ERR_AI_DEVICE_RANGE : AIOM_ERR_AI_RANGE;
    handle->ai_range = AiRange;
    return 0;
}

long AioSetAoRangeAll(short Id, short AoRange)
{
    rig_handle *handle = lookup(Id);
    double low, high;
    if (handle == NULL)
        return AIOM_ERR_INVALID_ID;
    if (!(client_shared->devices[handle->device].kinds & KIND_AO))
        return AIOM_ERR_NOT_SUPPORTED;
    if (range_limits(AoRange, &low, &high) != 0)
        return AoRange >= 0 && AoRange <= 150 ? AIOM_ERR_AO_DEVICE_RANGE : AIOM_ERR_AO_RANGE;
    handle->ao_range = AoRange;
    return 0;
}

static long read_inputs(short Id, short first, short count, float *AiData)
{
    rig_handle *handle = lookup(Id);
    if (handle == NULL)
        return AIOM_ERR_INVALID_ID;
    rig_device *device = &client_shared->devices[handle->device];
    if (!(device->kinds & KIND_AI))
        return AIOM_ERR_NOT_SUPPORTED;
    if (AiData == NULL)
        return AIOM_ERR_PTR_AI_DATA;
    if (first < 0 || count < 1)
        return AIOM_ERR_AI_CHANNEL;
    if (first + count > device->ai_channels)
        return AIOM_ERR_AI_DEVICE_CHANNEL;
    float volts[RIG_MAX_CHANNELS];
    if (!rig_alive() || block_read(&device->ai, volts, first, count, NULL, NULL) != 0)
        return AIOM_ERR_TIMEOUT;
    for (int i = 0; i < count; i++)
        AiData[i] = convert_16bit(volts[i], handle->ai_range);
    return 0;
}

long AioSingleAiEx(short Id, short AiChannel, float *AiData)
{
    return read_inputs(Id, AiChannel, 1, AiData);
}

long AioMultiAiEx(short Id, short AiChannels, float *AiData)
{
    return read_inputs(Id, 0, AiChannels, AiData);
}

static long write_outputs(short Id, short first, short count, const float *AoData, long count_error)
{
    rig_handle *handle = lookup(Id);
    if (handle == NULL)
        return AIOM_ERR_INVALID_ID;
    rig_device *device = &client_shared->devices[handle->device];
    if (!(device->kinds & KIND_AO))
        return AIOM_ERR_NOT_SUPPORTED;
    if (AoData == NULL)
        return AIOM_ERR_PTR_AO_DATA;
    if (first < 0 || count < 1)
        return count_error;
    if (first + count > device->ao_channels)
        return AIOM_ERR_AO_DEVICE_CHANNEL;
    float volts[RIG_MAX_CHANNELS];
    for (int i = 0; i < count; i++) {
        if (!isfinite(AoData[i]))
            return AIOM_ERR_DA_ERROR;
        volts[i] = convert_16bit(AoData[i], handle->ao_range);
    }
    if (!rig_alive())
        return AIOM_ERR_TIMEOUT;
    block_write(&device->ao, volts, first, count, monotonic_ns());
    return 0;
}

long AioSingleAoEx(short Id, short AoChannel, float AoData)
{
    return write_outputs(Id, AoChannel, 1, &AoData, AIOM_ERR_AO_CHANNEL);
}

long AioMultiAoEx(short Id, short AoChannels, float *AoData)
{
    return write_outputs(Id, 0, AoChannels, AoData, AIOM_ERR_AO_CHANNELS);
}

long AioGetErrorString(long ErrorCode, char *ErrorString)
{
    if (ErrorString == NULL)
        return AIOM_ERR_PTR_ERR_STR;
    const char *text;
    switch (ErrorCode) {
    case 0: text = "Normal completed"; break;
    case AIOM_ERR_DEVICE_NAME: text = "The device name is not registered (no such device on the rig emulator)"; break;
    case AIOM_ERR_INVALID_ID: text = "Invalid ID was specified"; break;
    case AIOM_ERR_CREATE_FILE:
        text = "Failed to get the device handle: the rig emulator is not running (start it with pneubend emulate-rig, "
               "and give both the same PNEUBEND_RIG_SHM)";
        break;
    case AIOM_ERR_PTR_DEVICE_NAME: text = "The DeviceName pointer is NULL"; break;
    case AIOM_ERR_PTR_ID: text = "The Id pointer is NULL"; break;
    case AIOM_ERR_PTR_ERR_STR: text = "The ErrorString pointer is NULL"; break;
    case AIOM_ERR_AI_RANGE: text = "AiRange is out of the function's range"; break;
    case AIOM_ERR_AI_CHANNEL: text = "AiChannel is out of the function's range"; break;
    case AIOM_ERR_PTR_AI_DATA: text = "The AiData pointer is NULL"; break;
    case AIOM_ERR_AO_CHANNEL: text = "AoChannel is out of the function's range"; break;
    case AIOM_ERR_AO_CHANNELS: text = "AoChannels is out of the function's range"; break;
    case AIOM_ERR_PTR_AO_DATA: text = "The AoData pointer is NULL"; break;
    case AIOM_ERR_AO_RANGE: text = "AoRange is out of the function's range"; break;
    case AIOM_ERR_NOT_SUPPORTED: text = "This function cannot be used with this device"; break;
    case AIOM_ERR_AI_DEVICE_RANGE: text = "AiRange is not supported by this device"; break;
    case AIOM_ERR_AI_DEVICE_CHANNEL: text = "AiChannel is beyond this device's channels"; break;
    case AIOM_ERR_AO_DEVICE_CHANNEL: text = "AoChannel is beyond this device's channels"; break;
    case AIOM_ERR_DA_ERROR: text = "D/A conversion error (the output value is not a number)"; break;
    case AIOM_ERR_AO_DEVICE_RANGE: text = "AoRange is not supported by this device"; break;
    case AIOM_ERR_TIMEOUT: text = "Communication timeout: the rig emulator stopped responding"; break;
    default: snprintf(ErrorString, 256, "Unknown error code %ld", ErrorCode); return 0;
    }
    snprintf(ErrorString, 256, "%s", text);
    return 0;
}
