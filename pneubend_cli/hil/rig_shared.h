/*
 * The rig emulator's shared file, for the emulated driver libraries (caio_emulator.c,
 * nidaqmx_emulator.c) and the emulator process (`pneubend emulate-rig`) alike.
 *
 * The file holds the voltages at the boards' connectors: the emulator process publishes
 * the inputs every tick from the digital twin and reads the outputs a client last wrote.
 * A driver library includes this file once and exports, besides its driver's functions,
 * the RigEmu* functions below (the emulator's side, and RigEmuClientPath for a client's
 * claim on its boards), so either library serves the emulator process.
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
 */

#ifndef RIG_SHARED_H
#define RIG_SHARED_H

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
#define RIG_DEFAULT_PATH "/dev/shm/pneubend-rig"
#define RIG_WAIT_LIMIT_NS 500000000LL /* how long a reader or writer waits on a block held by another */
#define RIG_SPINS_BETWEEN_YIELDS 1024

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

/* What a 16-bit converter over [low, high] makes of `volts`: clipped, then the nearest code. */
static float quantise_16bit(double volts, double low, double high)
{
    if (volts < low)
        volts = low;
    if (volts > high)
        volts = high;
    double step = (high - low) / 65535.0;
    return (float)(low + nearbyint((volts - low) / step) * step);
}

/* The client side's mapping of the shared file (NULL until a device is opened). */
static rig_shared *client_shared;

static int rig_alive(void)
{
    if (!__atomic_load_n(&client_shared->running, __ATOMIC_ACQUIRE))
        return 0;
    int64_t age = monotonic_ns() - __atomic_load_n(&client_shared->heartbeat_ns, __ATOMIC_ACQUIRE);
    return age <= client_shared->stale_after_ns;
}

/* The client's mapping, remapped when the emulator stopped (it may have restarted on a new file); NULL if no
   emulator is running. `*remapped` is set when earlier handles are void. */
static rig_shared *client_rig(int *remapped)
{
    *remapped = 0;
    if (client_shared != NULL && !rig_alive()) {
        munmap(client_shared, sizeof(rig_shared));
        client_shared = NULL;
        *remapped = 1;
    }
    if (client_shared == NULL)
        client_shared = map_file(shared_path(), O_RDWR);
    if (client_shared == NULL || !rig_alive())
        return NULL;
    return client_shared;
}

/* The index of the board named `name` on the rig, or -1. */
static int find_device(const char *name)
{
    for (int i = 0; i < client_shared->device_count; i++)
        if (strncmp(client_shared->devices[i].name, name, RIG_NAME_LEN) == 0)
            return i;
    return -1;
}

/*
 * Not a driver function: the shared file this library's boards live in. One host may run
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

#endif
