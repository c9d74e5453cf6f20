/* A realtime-clock shifter for the clock-step test (LD_PRELOAD): every
 * CLOCK_REALTIME reading of the process (clock_gettime, gettimeofday, time;
 * Cyclone's dds_time() among them) is offset by the int64 nanoseconds stored
 * in the file named by GAZE_CLOCK_SHIFT_FILE (mapped shared: the test
 * changes it while the process runs, which is a step of that process's
 * "computer clock"). CLOCK_MONOTONIC is untouched, as on a real computer
 * whose clock is stepped by NTP or a user.
 * The kernel's CLOCK_REALTIME is not shifted, so absolute realtime deadlines
 * handed to it (pthread_cond_timedwait: Cyclone's timed waits) are shifted
 * back: a wait computed as "shifted now + 100 ms" lasts 100 ms. (A wait
 * already armed when the shift changes is not stretched, as a real step
 * would stretch it.) */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

static volatile int64_t* shift_ns = 0;
typedef int (*clock_gettime_fn)(clockid_t, struct timespec*);
static clock_gettime_fn real_clock_gettime = 0;

typedef int (*cond_timedwait_fn)(pthread_cond_t*, pthread_mutex_t*, const struct timespec*);
static cond_timedwait_fn real_cond_timedwait = 0;

static clock_gettime_fn find_real(void) {
  /* dlsym returns an object pointer; POSIX guarantees it converts. */
  void* p = dlsym(RTLD_NEXT, "clock_gettime");
  clock_gettime_fn f;
  memcpy(&f, &p, sizeof f);
  return f;
}

__attribute__((constructor)) static void clock_shift_init(void) {
  real_clock_gettime = find_real();
  {
    void* p = dlsym(RTLD_NEXT, "pthread_cond_timedwait");
    memcpy(&real_cond_timedwait, &p, sizeof real_cond_timedwait);
  }
  const char* path = getenv("GAZE_CLOCK_SHIFT_FILE");
  if (!path) return;
  int fd = open(path, O_RDONLY);
  if (fd < 0) return;
  void* p = mmap(0, sizeof(int64_t), PROT_READ, MAP_SHARED, fd, 0);
  close(fd);
  if (p != MAP_FAILED) shift_ns = (volatile int64_t*)p;
}

static void add_shift(struct timespec* ts) {
  if (!shift_ns) return;
  const int64_t s = __atomic_load_n(shift_ns, __ATOMIC_RELAXED);
  int64_t ns = (int64_t)ts->tv_sec * 1000000000LL + ts->tv_nsec + s;
  ts->tv_sec = (time_t)(ns / 1000000000LL);
  ts->tv_nsec = (long)(ns % 1000000000LL);
  if (ts->tv_nsec < 0) {
    ts->tv_nsec += 1000000000L;
    ts->tv_sec -= 1;
  }
}

int clock_gettime(clockid_t clk, struct timespec* ts) {
  if (!real_clock_gettime) real_clock_gettime = find_real();
  const int rc = real_clock_gettime(clk, ts);
  if (rc == 0 && (clk == CLOCK_REALTIME || clk == CLOCK_REALTIME_COARSE)) add_shift(ts);
  return rc;
}

int gettimeofday(struct timeval* restrict tv, void* restrict tz) {
  (void)tz;
  struct timespec ts;
  const int rc = clock_gettime(CLOCK_REALTIME, &ts);
  if (rc == 0) {
    tv->tv_sec = ts.tv_sec;
    tv->tv_usec = ts.tv_nsec / 1000;
  }
  return rc;
}

time_t time(time_t* t) {
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  if (t) *t = ts.tv_sec;
  return ts.tv_sec;
}

int pthread_cond_timedwait(pthread_cond_t* restrict c, pthread_mutex_t* restrict m, const struct timespec* restrict abstime) {
  if (!real_cond_timedwait) {
    void* p = dlsym(RTLD_NEXT, "pthread_cond_timedwait");
    memcpy(&real_cond_timedwait, &p, sizeof real_cond_timedwait);
  }
  if (!shift_ns) return real_cond_timedwait(c, m, abstime);
  struct timespec t = *abstime;
  const int64_t s = __atomic_load_n(shift_ns, __ATOMIC_RELAXED);
  int64_t ns = (int64_t)t.tv_sec * 1000000000LL + t.tv_nsec - s;
  t.tv_sec = (time_t)(ns / 1000000000LL);
  t.tv_nsec = (long)(ns % 1000000000LL);
  if (t.tv_nsec < 0) {
    t.tv_nsec += 1000000000L;
    t.tv_sec -= 1;
  }
  return real_cond_timedwait(c, m, &t);
}
