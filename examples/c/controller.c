/*
 * controller.c -- a C controller client of the WEC estimation service, over libwec_client.
 *
 * Subscribes to one WEC's estimates (WEC 0, EKF by default) in a deployment (--prefix), prints
 * f_ex, v and the end-to-end latency (CLOCK_MONOTONIC now - sensor_send_time_ns) once per
 * second, optionally records every estimate it received to CSV in wec-record's format
 * (--record FILE), and stops on SIGINT / SIGTERM or after --duration seconds, printing a
 * summary line. See examples/c/README.md for building and running it.
 *
 *   controller [--prefix wec_] [--wec 0] [--filter ekf|kf] [--duration S] [--record FILE]
 *
 * Exit codes: 0 clean stop, 1 runtime error (the library's message is printed), 2 usage error.
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "wec_client.h"

/* ------------------------------------------------------------------------------------------ */
/* Stop on SIGINT / SIGTERM: the handler only sets a flag; a wait in progress returns         */
/* WEC_CLIENT_INTERRUPTED (no SA_RESTART), and every wait is at most 100 ms anyway.            */

static volatile sig_atomic_t stop_requested = 0;

static void on_signal(int signo) {
    (void)signo;
    stop_requested = 1;
}

static int install_signal_handlers(void) {
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: let blocking waits return */
    return sigaction(SIGINT, &sa, NULL) == 0 && sigaction(SIGTERM, &sa, NULL) == 0 ? 0 : -1;
}

static uint64_t monotonic_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

/* ------------------------------------------------------------------------------------------ */
/* CSV text in wec-record's format (services/libs/formats/src/csv/text.rs).                    */

/* t_s: the sample time exactly, from integer ns: "secs" or "secs.frac", the 9-digit fraction
 * with its trailing zeros trimmed; "0" for zero. */
static void format_t_s(char *buf, size_t len, uint64_t ns) {
    uint64_t secs = ns / 1000000000u, frac = ns % 1000000000u;
    if (frac == 0) {
        snprintf(buf, len, "%" PRIu64, secs);
        return;
    }
    int digits = 9;
    while (frac % 10 == 0) {
        frac /= 10;
        digits--;
    }
    snprintf(buf, len, "%" PRIu64 ".%0*" PRIu64, secs, digits, frac);
}

/* A float as Rust's `{}` Display writes it: the shortest digits that parse back to the same
 * double, laid out without an exponent ("0.0000001", "1000000000000000000000", "-0"), "NaN",
 * "inf", "-inf". The digits: the smallest precision p (1..17) whose correctly rounded %.*e text
 * round-trips through strtod; where that rounding was an exact tie (the value's decimal
 * expansion ends in a 5 right after the p-th digit), Rust takes the upper candidate, so this
 * does too. buf: at least 400 bytes (the longest text is 327 bytes). */
static void format_f64(char *buf, size_t len, double x) {
    if (isnan(x)) {
        snprintf(buf, len, "NaN");
        return;
    }
    if (isinf(x)) {
        snprintf(buf, len, x < 0 ? "-inf" : "inf");
        return;
    }
    const char *sign = signbit(x) ? "-" : "";
    if (x == 0.0) {
        snprintf(buf, len, "%s0", sign);
        return;
    }
    double ax = fabs(x);
    char sci[64];
    int p = 17;
    /* Most estimator values need 15-17 digits: try 15 first, then walk to the shortest. */
    snprintf(sci, sizeof sci, "%.*e", 14, ax);
    if (strtod(sci, NULL) == ax) {
        p = 15;
        while (p > 1) {
            char shorter[64];
            snprintf(shorter, sizeof shorter, "%.*e", p - 2, ax);
            if (strtod(shorter, NULL) != ax) break;
            memcpy(sci, shorter, sizeof sci);
            p--;
        }
    } else {
        for (p = 16; p <= 17; p++) {
            snprintf(sci, sizeof sci, "%.*e", p - 1, ax);
            if (strtod(sci, NULL) == ax) break;
        }
    }
    /* sci = "d.ddde[+-]XX" with p digits */
    char digits[24];
    int n = 0;
    for (const char *c = sci; *c && *c != 'e'; c++)
        if (*c != '.') digits[n++] = *c;
    digits[n] = '\0';
    int exp10 = atoi(strchr(sci, 'e') + 1);

    /* Tie check: is the exact value digits[0..p) followed by exactly "5"? */
    {
        char longer[64];
        snprintf(longer, sizeof longer, "%.*e", p, ax); /* p+1 digits */
        const char *e = strchr(longer, 'e');
        if (e && e[-1] == '5') {
            static char exact[800];
            snprintf(exact, sizeof exact, "%.*e", 780, ax); /* glibc prints the exact expansion */
            /* exact: d.ddd...; the digit after the p-th significant digit is at index p + 1 */
            int tie = exact[p + 1] == '5';
            for (int i = p + 2; tie && exact[i] && exact[i] != 'e'; i++)
                if (exact[i] != '0') tie = 0;
            /* glibc rounds ties to even: the upper candidate is the truncation + 1 ulp */
            if (tie) {
                char up[24];
                memcpy(up, exact, 1);
                memcpy(up + 1, exact + 2, (size_t)(p - 1));
                up[p] = '\0';
                int exp_up = atoi(strchr(exact, 'e') + 1);
                int i = p - 1;
                while (i >= 0 && up[i] == '9') up[i--] = '0';
                if (i >= 0) {
                    up[i]++;
                } else { /* 99..9 -> 100..0 */
                    memmove(up + 1, up, (size_t)p);
                    up[0] = '1';
                    up[p] = '\0';
                    exp_up++;
                }
                char check[64];
                snprintf(check, sizeof check, "%c.%se%d", up[0], up + 1, exp_up);
                if (strtod(check, NULL) == ax) {
                    memcpy(digits, up, (size_t)p + 1);
                    exp10 = exp_up;
                }
            }
        }
    }
    /* drop trailing zeros of the digits (e.g. "10" for 1e1 when p was forced to 2) */
    while (n > 1 && digits[n - 1] == '0') digits[--n] = '\0';

    /* lay out digits * 10^(exp10 - (n - 1)) without an exponent */
    char *o = buf;
    char *end = buf + len - 1;
#define PUT(ch)                                                                                 \
    do {                                                                                        \
        if (o < end) *o++ = (ch);                                                               \
    } while (0)
    if (*sign) PUT('-');
    if (exp10 < 0) {
        PUT('0');
        PUT('.');
        for (int i = 0; i < -exp10 - 1; i++) PUT('0');
        for (int i = 0; i < n; i++) PUT(digits[i]);
    } else if (exp10 >= n - 1) {
        for (int i = 0; i < n; i++) PUT(digits[i]);
        for (int i = 0; i < exp10 - (n - 1); i++) PUT('0');
    } else {
        for (int i = 0; i <= exp10; i++) PUT(digits[i]);
        PUT('.');
        for (int i = exp10 + 1; i < n; i++) PUT(digits[i]);
    }
#undef PUT
    *o = '\0';
}

static int write_row(FILE *f, const WecEstimate *e) {
    char t[40], v[6][400];
    format_t_s(t, sizeof t, e->sample_time_ns);
    const double values[6] = {e->f_ex_n, e->v_mps, e->z_m, e->var_f_ex_n2, e->var_v_m2ps2, e->nis};
    for (int i = 0; i < 6; i++) format_f64(v[i], sizeof v[i], values[i]);
    return fprintf(f, "%s,%s,%s,%s,%s,%s,%s,%" PRIu32 ",%" PRIu64 "\n", t, v[0], v[1], v[2], v[3],
                   v[4], v[5], e->flags, e->seq);
}

/* ------------------------------------------------------------------------------------------ */
/* Latency percentiles: a histogram of 1 us buckets up to 100 ms, allocated once.              */

#define LATENCY_BUCKETS 100000
static uint32_t latency_hist[LATENCY_BUCKETS + 1];
static uint64_t latency_count = 0, latency_max_ns = 0;

static void latency_add(uint64_t ns) {
    uint64_t us = ns / 1000;
    latency_hist[us < LATENCY_BUCKETS ? us : LATENCY_BUCKETS]++;
    latency_count++;
    if (ns > latency_max_ns) latency_max_ns = ns;
}

static double latency_percentile_us(double q) {
    if (latency_count == 0) return 0.0;
    uint64_t rank = (uint64_t)ceil(q * (double)latency_count), seen = 0;
    if (rank == 0) rank = 1;
    for (int i = 0; i <= LATENCY_BUCKETS; i++) {
        seen += latency_hist[i];
        if (seen >= rank) return (double)i;
    }
    return (double)LATENCY_BUCKETS;
}

/* ------------------------------------------------------------------------------------------ */

static void usage(FILE *f) {
    fprintf(f, "usage: controller [--prefix P] [--wec ID] [--filter ekf|kf] [--duration S] "
               "[--record FILE]\n"
               "  --prefix P      the deployment's iceoryx2 prefix (default wec_)\n"
               "  --wec ID        the WEC id (default 0)\n"
               "  --filter F      ekf or kf (default ekf)\n"
               "  --duration S    stop after S seconds (default: run until SIGINT/SIGTERM)\n"
               "  --record FILE   write every estimate received to FILE (wec-record's CSV)\n");
}

static void print_error(const char *what, WecClientResult rc) {
    char msg[512];
    if (wec_client_last_error_message(msg, sizeof msg) == WEC_CLIENT_BUFFER_TOO_SMALL)
        strcpy(msg + sizeof msg - 4, "...");
    fprintf(stderr, "controller: %s: %s: %s\n", what, wec_client_result_name(rc), msg);
}

/* Test hook (tests/tests/c_client.rs): reads lines of 16 hex digits (the bits of a double) or
 * "t <ns>" from stdin and prints their CSV text, one per line. */
static int selftest_format(void) {
    char line[128], out[400];
    while (fgets(line, sizeof line, stdin)) {
        if (line[0] == 't') {
            format_t_s(out, sizeof out, strtoull(line + 1, NULL, 10));
        } else {
            uint64_t bits = strtoull(line, NULL, 16);
            double x;
            memcpy(&x, &bits, sizeof x);
            format_f64(out, sizeof out, x);
        }
        printf("%s\n", out);
    }
    return fflush(stdout) == 0 ? 0 : 1;
}

int main(int argc, char **argv) {
    if (argc == 2 && !strcmp(argv[1], "--selftest-format")) return selftest_format();
    const char *prefix = WEC_DEFAULT_PREFIX, *filter = "ekf", *record = NULL;
    unsigned long wec_id = 0;
    double duration_s = 0.0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *val = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            usage(stdout);
            return 0;
        }
        if (!val) {
            fprintf(stderr, "controller: %s needs a value\n", a);
            usage(stderr);
            return 2;
        }
        char *endp = NULL;
        errno = 0;
        if (!strcmp(a, "--prefix")) {
            prefix = val;
        } else if (!strcmp(a, "--filter")) {
            filter = val;
        } else if (!strcmp(a, "--record")) {
            record = val;
        } else if (!strcmp(a, "--wec")) {
            wec_id = strtoul(val, &endp, 10);
            if (errno || *endp || wec_id > UINT32_MAX || val[0] == '-') {
                fprintf(stderr, "controller: --wec %s: not a WEC id (0 to %u)\n", val, UINT32_MAX);
                return 2;
            }
        } else if (!strcmp(a, "--duration")) {
            duration_s = strtod(val, &endp);
            if (errno || *endp || !(duration_s >= 0.0) || duration_s > 1e9) {
                fprintf(stderr, "controller: --duration %s: not a number of seconds >= 0\n", val);
                return 2;
            }
        } else {
            fprintf(stderr, "controller: unknown argument %s\n", a);
            usage(stderr);
            return 2;
        }
        i++;
    }
    if (install_signal_handlers() != 0) {
        perror("controller: sigaction");
        return 1;
    }

    WecClient *client = NULL;
    WecSubscription *sub = NULL;
    WecClientResult rc = wec_client_open(prefix, &client);
    if (rc != WEC_CLIENT_OK) {
        print_error("opening the deployment", rc);
        return rc == WEC_CLIENT_INVALID_ARGUMENT ? 2 : 1;
    }
    rc = wec_client_subscribe(client, (uint32_t)wec_id, filter, WEC_CLIENT_WITH_STATUS, &sub);
    if (rc != WEC_CLIENT_OK) {
        print_error("subscribing", rc);
        wec_client_close(client);
        return rc == WEC_CLIENT_INVALID_ARGUMENT ? 2 : 1;
    }
    FILE *csv = NULL;
    if (record) {
        csv = fopen(record, "w");
        if (!csv) {
            fprintf(stderr, "controller: --record %s: %s\n", record, strerror(errno));
            wec_client_unsubscribe(sub);
            wec_client_close(client);
            return 1;
        }
        fprintf(csv, "t_s,f_ex_n,v_mps,z_m,var_f_ex,var_v,nis,flags,seq\n");
    }
    uint32_t publishers = 0;
    wec_client_publishers(sub, &publishers);
    fprintf(stderr,
            "ready: subscribed to wec/%lu/estimate/%s in prefix %s (libwec_client %s, %u "
            "publisher(s) connected)\n",
            wec_id, filter, prefix, wec_client_version(), publishers);

    const uint64_t start_ns = monotonic_ns();
    const uint64_t stop_ns =
        duration_s > 0.0 ? start_ns + (uint64_t)(duration_s * 1e9) : UINT64_MAX;
    uint64_t next_print_ns = start_ns + 1000000000u;
    uint64_t received = 0, lost = 0, last_seq = 0, restarts = 0, last_latency_ns = 0;
    int have_seq = 0, exit_code = 0;
    WecEstimate e, last;
    memset(&last, 0, sizeof last);

    for (;;) {
        uint64_t now = monotonic_ns();
        int stopping = stop_requested || now >= stop_ns;
        /* wait at most 100 ms (so the stop flag and the per-second print are seen); when
         * stopping, take what is still queued without waiting, then leave. */
        uint32_t timeout_ms = 100;
        if (stopping) timeout_ms = 0;
        else if (stop_ns - now < 100000000u) timeout_ms = (uint32_t)((stop_ns - now) / 1000000u) + 1;
        rc = wec_client_take_next(sub, timeout_ms, &e);
        if (rc == WEC_CLIENT_OK) {
            uint64_t latency_ns = wec_client_monotonic_ns() - e.sensor_send_time_ns;
            latency_add(latency_ns);
            last_latency_ns = latency_ns;
            if (have_seq && e.seq > last_seq + 1) lost += e.seq - last_seq - 1;
            if (have_seq && e.seq <= last_seq) restarts++;
            last_seq = e.seq;
            have_seq = 1;
            received++;
            last = e;
            /* your control law goes here: e.f_ex_n, e.v_mps (skip ESTIMATE_CONVERGING ones) */
            if (csv && write_row(csv, &e) < 0) {
                fprintf(stderr, "controller: writing %s: %s\n", record, strerror(errno));
                exit_code = 1;
                break;
            }
        } else if (rc == WEC_CLIENT_TIMEOUT || rc == WEC_CLIENT_INTERRUPTED) {
            if (stopping) break;
        } else {
            print_error("receiving", rc);
            exit_code = 1;
            break;
        }
        now = monotonic_ns();
        if (now >= next_print_ns) {
            next_print_ns += 1000000000u;
            if (received > 0) {
                /* the last estimate received, and its latency at receipt */
                printf("t=%.3f s seq=%" PRIu64 " f_ex=%.3f N v=%.4f m/s flags=0x%02" PRIx32
                       " latency=%.1f us (p50 %.0f us, p99 %.0f us)\n",
                       (double)last.sample_time_ns * 1e-9, last.seq, last.f_ex_n, last.v_mps,
                       last.flags, (double)last_latency_ns * 1e-3, latency_percentile_us(0.50),
                       latency_percentile_us(0.99));
            } else {
                wec_client_publishers(sub, &publishers);
                printf("waiting: no estimate yet (%u publisher(s) connected)\n", publishers);
            }
            WecEstimatorStatus st;
            if (wec_client_latest_status(sub, &st) == WEC_CLIENT_OK)
                printf("status: received %" PRIu64 " published %" PRIu64 " flags=0x%" PRIx32
                       " input %.1f Hz\n",
                       st.received, st.published, st.flags, st.input_rate_hz);
            fflush(stdout);
        }
    }

    if (csv && fclose(csv) != 0) {
        fprintf(stderr, "controller: closing %s: %s\n", record, strerror(errno));
        exit_code = 1;
    }
    wec_client_unsubscribe(sub);
    wec_client_close(client);
    fprintf(stderr,
            "summary: received %" PRIu64 " estimates, lost %" PRIu64 ", restarts %" PRIu64
            ", latency p50 %.0f us p99 %.0f us max %.1f us\n",
            received, lost, restarts, latency_percentile_us(0.50), latency_percentile_us(0.99),
            (double)latency_max_ns * 1e-3);
    return exit_code;
}
