/*
 * A stand-in for CONTEC's libcaio.so, backed by the pneubend rig emulator.
 *
 * It exports the CAIO functions the daq backend calls (AioInit, AioExit,
 * AioResetDevice, AioSetAiRangeAll, AioSetAoRangeAll, AioSingleAiEx, AioMultiAiEx,
 * AioSingleAoEx, AioMultiAoEx, AioGetErrorString) with CAIO's prototypes and error
 * codes, so the backend runs against it unchanged: real ctypes calls, real pacing,
 * real safety paths. One function is no CAIO's: RigEmuClientPath names the rig it
 * serves, for the client's claim on its boards. Instead of driving boards, it reads and writes the voltages
 * at the boards' connectors in a shared-memory file that the emulator process
 * (`pneubend emulate-rig`) keeps up to date at real time from the digital twin.
 *
 * The board itself lives here: each read clips the connector voltage to the
 * input range and quantises it to 16 bits; each write clips and quantises to the
 * output range. The analog world (valve, chamber, sensors) lives in the emulator.
 *
 * The emulator side of the same file is the RigEmu* functions below.
 *
 * Concurrency: each voltage block is a sequence lock. A writer makes the sequence
 * odd, writes, makes it even; a reader retries until it sees the same even
 * sequence before and after copying. Readers never block a writer. Every wait is
 * bounded in time (RIG_WAIT_LIMIT_NS), yielding the processor while it waits: a
 * writer descheduled mid-write (a stalled machine) delays a reader, and only a
 * writer that died mid-write makes it give up -- after which the next writer takes
 * the block over. A dead emulator is noticed by its heartbeat going stale.
 *
 * The shared file is named by the environment variable PNEUBEND_RIG_SHM
 * (default /dev/shm/pneubend-rig).
 *
 * Build: cc -O2 -shared -fPIC -o libcaio-emulator.so caio_emulator.c
 */

#define _GNU_SOURCE
#include <fcntl.h>
#include <math.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define RIG_MAGIC 0x4749524eu /* "NRIG" */
#define RIG_VERSION 1u
#define RIG_MAX_DEVICES 4
#define RIG_MAX_CHANNELS 16
#define RIG_NAME_LEN 32
#define RIG_MAX_HANDLES 16
#define RIG_DEFAULT_PATH "/dev/shm/pneubend-rig"
#define RIG_WAIT_LIMIT_NS 500000000LL /* how long a reader or writer waits on a block held by another */
#define RIG_SPINS_BETWEEN_YIELDS 1024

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

enum { KIND_AI = 1, KIND_AO = 2 };

typedef struct {
    uint32_t seq;
    uint32_t reserved;
    int64_t stamp_ns;   /* CLOCK_MONOTONIC time of the latest write */
    uint64_t count;     /* writes so far */
    uint32_t volts_bits[RIG_MAX_CHANNELS]; /* float volts, stored as their bits */
} rig_block;

typedef struct {
    char name[RIG_NAME_LEN];
    int32_t kinds;
    int32_t ai_channels;
    int32_t ao_channels;
    int32_t reserved;
    rig_block ai; /* connector voltages, written by the emulator */
    rig_block ao; /* output voltages, written by this library */
} rig_device;

typedef struct {
    uint32_t magic;
    uint32_t version;
    int32_t emulator_pid;
    int32_t running;
    int64_t heartbeat_ns;
    int64_t stale_after_ns;
    int32_t device_count;
    int32_t reserved;
    rig_device devices[RIG_MAX_DEVICES];
} rig_shared;

typedef struct {
    int in_use;
    int device;
    short ai_range;
    short ao_range;
} rig_handle;

/* ---- shared helpers ------------------------------------------------------ */

static int64_t monotonic_ns(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (int64_t)now.tv_sec * 1000000000LL + now.tv_nsec;
}

static const char *shared_path(void)
{
    const char *path = getenv("PNEUBEND_RIG_SHM");
    return (path && *path) ? path : RIG_DEFAULT_PATH;
}

/* True once a wait begun at *since_ns (0: not begun) has lasted RIG_WAIT_LIMIT_NS; yields meanwhile. */
static int waited_too_long(unsigned attempt, int64_t *since_ns)
{
    if (attempt % RIG_SPINS_BETWEEN_YIELDS != RIG_SPINS_BETWEEN_YIELDS - 1)
        return 0;
    int64_t now = monotonic_ns();
    if (*since_ns == 0)
        *since_ns = now;
    sched_yield();
    return now - *since_ns > RIG_WAIT_LIMIT_NS;
}

static void block_write(rig_block *block, const float *volts, int first, int count, int64_t stamp_ns)
{
    uint32_t seq;
    int64_t since_ns = 0;
    for (unsigned attempt = 0;; attempt++) { /* several writers (two clients, say) take turns */
        seq = __atomic_load_n(&block->seq, __ATOMIC_RELAXED) & ~1u;
        if (__atomic_compare_exchange_n(&block->seq, &seq, seq + 1, 0, __ATOMIC_ACQUIRE, __ATOMIC_RELAXED))
            break;
        if (waited_too_long(attempt, &since_ns)) {
            seq = __atomic_load_n(&block->seq, __ATOMIC_ACQUIRE) & ~1u; /* its writer died mid-write: take over */
            break;
        }
    }
    for (int i = 0; i < count; i++) {
        uint32_t bits;
        memcpy(&bits, &volts[i], sizeof bits);
        __atomic_store_n(&block->volts_bits[first + i], bits, __ATOMIC_RELAXED);
    }
    __atomic_store_n(&block->stamp_ns, stamp_ns, __ATOMIC_RELAXED);
    __atomic_store_n(&block->count, block->count + 1, __ATOMIC_RELAXED);
    __atomic_store_n(&block->seq, seq + 2, __ATOMIC_RELEASE);
}

/* Copy a consistent snapshot; returns 0, or -1 if the block stayed mid-write too long (its writer died). */
static int block_read(rig_block *block, float *volts, int first, int count, int64_t *stamp_ns, uint64_t *writes)
{
    int64_t since_ns = 0;
    for (unsigned attempt = 0;; attempt++) {
        uint32_t before = __atomic_load_n(&block->seq, __ATOMIC_ACQUIRE);
        if (!(before & 1u)) {
            for (int i = 0; i < count; i++) {
                uint32_t bits = __atomic_load_n(&block->volts_bits[first + i], __ATOMIC_RELAXED);
                memcpy(&volts[i], &bits, sizeof bits);
            }
            int64_t stamp = __atomic_load_n(&block->stamp_ns, __ATOMIC_RELAXED);
            uint64_t count_now = __atomic_load_n(&block->count, __ATOMIC_RELAXED);
            __atomic_thread_fence(__ATOMIC_ACQUIRE);
            if (__atomic_load_n(&block->seq, __ATOMIC_RELAXED) == before) {
                if (stamp_ns)
                    *stamp_ns = stamp;
                if (writes)
                    *writes = count_now;
                return 0;
            }
        }
        if (waited_too_long(attempt, &since_ns))
            return -1;
    }
}

static rig_shared *map_file(const char *path, int flags)
{
    int fd = open(path, flags);
    if (fd < 0)
        return NULL;
    struct stat info;
    if (fstat(fd, &info) != 0 || info.st_size < (off_t)sizeof(rig_shared)) {
        close(fd);
        return NULL;
    }
    void *memory = mmap(NULL, sizeof(rig_shared), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    close(fd);
    if (memory == MAP_FAILED)
        return NULL;
    rig_shared *shared = memory;
    if (shared->magic != RIG_MAGIC || shared->version != RIG_VERSION) {
        munmap(memory, sizeof(rig_shared));
        return NULL;
    }
    return shared;
}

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
    if (volts < low)
        volts = low;
    if (volts > high)
        volts = high;
    double step = (high - low) / 65535.0;
    return (float)(low + nearbyint((volts - low) / step) * step);
}

/* ---- the CAIO side: what the daq backend calls ------------------------------ */

static rig_shared *client_shared;
static rig_handle handles[RIG_MAX_HANDLES];

static int rig_alive(void)
{
    if (!__atomic_load_n(&client_shared->running, __ATOMIC_ACQUIRE))
        return 0;
    int64_t age = monotonic_ns() - __atomic_load_n(&client_shared->heartbeat_ns, __ATOMIC_ACQUIRE);
    return age <= client_shared->stale_after_ns;
}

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
    if (client_shared != NULL && !rig_alive()) {
        /* The emulator stopped (and may have restarted on a new file): handles to it are void. */
        munmap(client_shared, sizeof(rig_shared));
        client_shared = NULL;
        memset(handles, 0, sizeof handles);
    }
    if (client_shared == NULL)
        client_shared = map_file(shared_path(), O_RDWR);
    if (client_shared == NULL || !rig_alive())
        return AIOM_ERR_CREATE_FILE;
    int device = -1;
    for (int i = 0; i < client_shared->device_count; i++)
        if (strncmp(client_shared->devices[i].name, DeviceName, RIG_NAME_LEN) == 0)
            device = i;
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

/*
 * Not a CAIO function: the shared file this library's boards live in. One host may run
 * several emulated rigs, all with the same device names; a client claims a board by its
 * name and this file (returns 0, or -1 if the path does not fit in Size bytes).
 */
long RigEmuClientPath(char *Path, long Size)
{
    if (Path == NULL || Size < 1)
        return -1;
    return snprintf(Path, Size, "%s", shared_path()) < Size ? 0 : -1;
}

/* ---- the emulator side: what `pneubend emulate-rig` calls ------------------ */

static rig_shared *emulator_shared;
static char emulator_path[4096];

/* Begin a shared file at `path` (written to a temporary name until RigEmuStart). */
int RigEmuCreate(const char *path, long long stale_after_ns)
{
    char staging[4096 + 8];
    if (snprintf(emulator_path, sizeof emulator_path, "%s", path) >= (int)sizeof emulator_path)
        return -1;
    snprintf(staging, sizeof staging, "%s.new", path);
    unlink(staging);
    int fd = open(staging, O_RDWR | O_CREAT | O_EXCL, 0600);
    if (fd < 0)
        return -1;
    if (ftruncate(fd, sizeof(rig_shared)) != 0) {
        close(fd);
        return -1;
    }
    void *memory = mmap(NULL, sizeof(rig_shared), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    close(fd);
    if (memory == MAP_FAILED)
        return -1;
    emulator_shared = memory;
    memset(emulator_shared, 0, sizeof(rig_shared));
    emulator_shared->magic = RIG_MAGIC;
    emulator_shared->version = RIG_VERSION;
    emulator_shared->emulator_pid = getpid();
    emulator_shared->stale_after_ns = stale_after_ns;
    return 0;
}

/* Add a board; returns its index. A board may have inputs, outputs or both. */
int RigEmuAddDevice(const char *name, int ai_channels, int ao_channels)
{
    if (emulator_shared == NULL || emulator_shared->device_count >= RIG_MAX_DEVICES)
        return -1;
    if (ai_channels < 0 || ai_channels > RIG_MAX_CHANNELS || ao_channels < 0 || ao_channels > RIG_MAX_CHANNELS)
        return -1;
    int index = emulator_shared->device_count++;
    rig_device *device = &emulator_shared->devices[index];
    snprintf(device->name, RIG_NAME_LEN, "%s", name);
    device->kinds = (ai_channels ? KIND_AI : 0) | (ao_channels ? KIND_AO : 0);
    device->ai_channels = ai_channels;
    device->ao_channels = ao_channels;
    return index;
}

/* Publish the file under its name (replacing a dead emulator's) and mark the rig running. */
int RigEmuStart(long long now_ns)
{
    char staging[4096 + 8];
    if (emulator_shared == NULL)
        return -1;
    snprintf(staging, sizeof staging, "%s.new", emulator_path);
    __atomic_store_n(&emulator_shared->heartbeat_ns, (int64_t)now_ns, __ATOMIC_RELEASE);
    __atomic_store_n(&emulator_shared->running, 1, __ATOMIC_RELEASE);
    return rename(staging, emulator_path) == 0 ? 0 : -1;
}

/* Map an existing file to look at it (tests, monitors); the RigEmuRead* functions then read it. */
int RigEmuAttach(const char *path)
{
    if (emulator_shared != NULL) /* a monitor attaching again: one mapping at a time */
        munmap(emulator_shared, sizeof(rig_shared));
    emulator_shared = map_file(path, O_RDWR);
    return emulator_shared ? 0 : -1;
}

void RigEmuPublishAi(int device, const float *volts, int count, long long now_ns)
{
    block_write(&emulator_shared->devices[device].ai, volts, 0, count, now_ns);
    __atomic_store_n(&emulator_shared->heartbeat_ns, (int64_t)now_ns, __ATOMIC_RELEASE);
}

int RigEmuReadAo(int device, float *volts, int count, long long *stamp_ns, unsigned long long *writes)
{
    int64_t stamp;
    uint64_t count_now;
    if (block_read(&emulator_shared->devices[device].ao, volts, 0, count, &stamp, &count_now) != 0)
        return -1;
    *stamp_ns = stamp;
    *writes = count_now;
    return 0;
}

/* Mark the rig stopped (clients get a timeout from then on) and remove the file. */
void RigEmuStop(void)
{
    if (emulator_shared == NULL)
        return;
    __atomic_store_n(&emulator_shared->running, 0, __ATOMIC_RELEASE);
    unlink(emulator_path);
    munmap(emulator_shared, sizeof(rig_shared));
    emulator_shared = NULL;
}
