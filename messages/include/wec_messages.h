/*
 * wec_messages.h — the wire contract of the WEC estimation service, for C and C++ clients.
 *
 * Every payload the service exchanges over iceoryx2 (0.10.0 exactly) is declared here with the
 * same layout as the Rust definitions in messages/src/lib.rs (crate wec-messages), which are the
 * source of truth; messages/README.md documents every field. The test
 * messages/tests/c_layout.rs compiles this header and checks every size, alignment, field
 * offset, field type, type name and constant against the Rust crate (`cargo test -p
 * wec-messages`).
 *
 * iceoryx2 identifies a payload by its TYPE NAME, SIZE and ALIGNMENT: a client must declare the
 * payload type with exactly the type name given below (WEC_*_TYPE_NAME), or opening the service
 * fails with "incompatible types". The user header is none, i.e. iceoryx2's `()` (type name
 * "()", size 0, alignment 1). Each topic is two services of the same name: publish-subscribe
 * with the payload, and an event service the publisher notifies after every sample.
 *
 * Layout rules: only fixed-size integers and IEEE-754 binary64 `double`, native little-endian
 * (x86_64 / aarch64 Linux), 8-byte members first, no implicit padding (`_reserved` fields are
 * written as 0 and ignored by readers). A layout change bumps the ".vN" suffix of the type name.
 *
 * C11 or later (static assertions); usable from C++11 or later, where each struct also carries
 * the `IOX2_TYPE_NAME` member the iceoryx2 C++ bindings look for (C++17 for the inline static
 * member; it does not change the layout).
 */
#ifndef WEC_MESSAGES_H
#define WEC_MESSAGES_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------------------------ */
/* iceoryx2 type names (payload type details: name, sizeof, _Alignof)                          */
/* ------------------------------------------------------------------------------------------ */

#define WEC_SENSOR_SAMPLE_TYPE_NAME "wec::SensorSample.v1"
#define WEC_ESTIMATE_TYPE_NAME "wec::Estimate.v1"
#define WEC_PLANT_TRUTH_TYPE_NAME "wec::PlantTruth.v2"
#define WEC_ESTIMATOR_STATUS_TYPE_NAME "wec::EstimatorStatus.v2"
#define WEC_PTO_COMMAND_TYPE_NAME "wec::PtoCommand.v1"
#define WEC_EXCITATION_FORECAST_TYPE_NAME "wec::ExcitationForecast.v1"
/* The user header of every service: none (Rust `()`). */
#define WEC_USER_HEADER_TYPE_NAME "()"

#if defined(__cplusplus) && __cplusplus >= 201703L
#define WEC_CXX_TYPE_NAME(name) static constexpr const char *IOX2_TYPE_NAME = name;
#else
#define WEC_CXX_TYPE_NAME(name)
#endif

/* ------------------------------------------------------------------------------------------ */
/* Payloads                                                                                   */
/* ------------------------------------------------------------------------------------------ */

/*
 * One sensor sample of one WEC, published by the plant at the sample rate on
 * "wec/{id}/sensors". Type name "wec::SensorSample.v1", 48 bytes, alignment 8.
 */
typedef struct WecSensorSample {
    uint64_t seq;            /*  0: +1 per sample of this WEC, from 0; a decrease = restart     */
    uint64_t sample_time_ns; /*  8: ns, sample instant in the publisher's time base            */
    uint64_t send_time_ns;   /* 16: ns, CLOCK_MONOTONIC at send                                 */
    double z_m;              /* 24: m, measured heave position                                  */
    double f_em_n;           /* 32: N, measured electromagnetic (PTO) force                     */
    uint32_t wec_id;         /* 40: WEC id                                                      */
    uint32_t flags;          /* 44: WEC_SENSOR_* validity bits                                  */
    WEC_CXX_TYPE_NAME(WEC_SENSOR_SAMPLE_TYPE_NAME)
} WecSensorSample;

/*
 * One state estimate of one WEC, published by the estimator for every sensor sample on
 * "wec/{id}/estimate/ekf" or ".../kf". Type name "wec::Estimate.v1", 120 bytes, alignment 8.
 * End-to-end latency = (your CLOCK_MONOTONIC at receipt) - sensor_send_time_ns.
 */
typedef struct WecEstimate {
    uint64_t seq;                 /*   0: seq of the sensor sample it was computed from        */
    uint64_t sample_time_ns;      /*   8: ns, that sample's sample_time_ns                     */
    uint64_t sensor_send_time_ns; /*  16: ns, that sample's send_time_ns (CLOCK_MONOTONIC)     */
    uint64_t receive_time_ns;     /*  24: ns, CLOCK_MONOTONIC when the estimator received it   */
    uint64_t send_time_ns;        /*  32: ns, CLOCK_MONOTONIC when this estimate was sent      */
    double f_ex_n;                /*  40: N, estimated wave excitation force                   */
    double v_mps;                 /*  48: m/s, estimated heave velocity                        */
    double z_m;                   /*  56: m, estimated heave position                          */
    double var_f_ex_n2;           /*  64: N^2, variance of f_ex_n                              */
    double var_v_m2ps2;           /*  72: (m/s)^2, variance of v_mps                           */
    double var_z_m2;              /*  80: m^2, variance of z_m                                 */
    double innovation_m;          /*  88: m, measured - predicted z (0 if no update)           */
    double nis;                   /*  96: normalized innovation squared (0 if no update)       */
    uint32_t wec_id;              /* 104: WEC id                                               */
    uint32_t filter_kind;         /* 108: WEC_FILTER_KIND_EKF (1) or WEC_FILTER_KIND_KF (2)    */
    uint32_t flags;               /* 112: WEC_ESTIMATE_* status bits                           */
    uint32_t _reserved;           /* 116: 0                                                    */
    WEC_CXX_TYPE_NAME(WEC_ESTIMATE_TYPE_NAME)
} WecEstimate;

/*
 * The plant's ground truth at the instant of the sensor sample with the same seq (simulation
 * only), on "wec/{id}/truth". Type name "wec::PlantTruth.v2", 80 bytes, alignment 8.
 */
typedef struct WecPlantTruth {
    uint64_t seq;            /*  0: equals the SensorSample.seq of the same instant            */
    uint64_t sample_time_ns; /*  8: ns, publisher time base                                    */
    uint64_t send_time_ns;   /* 16: ns, CLOCK_MONOTONIC at send                                 */
    double eta_m;            /* 24: m, wave surface elevation                                   */
    double f_ex_n;           /* 32: N, true wave excitation force                               */
    double z_m;              /* 40: m, true heave position                                      */
    double v_mps;            /* 48: m/s, true heave velocity                                    */
    double f_em_n;           /* 56: N, true electromagnetic (PTO) force                         */
    double power_w;          /* 64: W, electrical power (load, or converter after copper loss)  */
    uint32_t wec_id;         /* 72: WEC id                                                      */
    uint32_t flags;          /* 76: WEC_TRUTH_* power take-off state bits                       */
    WEC_CXX_TYPE_NAME(WEC_PLANT_TRUTH_TYPE_NAME)
} WecPlantTruth;

/*
 * Estimator heartbeat, once per second per WEC and filter kind, on "wec/{id}/status/ekf" or
 * ".../kf". Counters are totals since the estimator started; proc_* and input_rate_hz cover the
 * last heartbeat interval. Type name "wec::EstimatorStatus.v2", 152 bytes, alignment 8.
 */
typedef struct WecEstimatorStatus {
    uint64_t send_time_ns;       /*   0: ns, CLOCK_MONOTONIC at send                            */
    uint64_t uptime_ns;          /*   8: ns since the estimator started                         */
    uint64_t received;           /*  16: sensor samples received                                */
    uint64_t used;               /*  24: samples used in a measurement update                   */
    uint64_t rejected;           /*  32: samples rejected (predict only)                        */
    uint64_t dropped;            /*  40: duplicate or out-of-order samples dropped              */
    uint64_t gap_filled;         /*  48: missing sample periods predicted through               */
    uint64_t gated;              /*  56: updates skipped by the NIS gate                        */
    uint64_t resets;             /*  64: filter resets                                          */
    uint64_t published;          /*  72: estimates published                                    */
    uint64_t last_seq;           /*  80: seq of the last sample received (0 if none)            */
    uint64_t last_sample_age_ns; /*  88: ns since the last sample's receipt (UINT64_MAX: none)  */
    uint64_t proc_p50_ns;        /*  96: ns, median of Estimate send_time_ns - receive_time_ns  */
    uint64_t proc_p99_ns;        /* 104: ns, 99th percentile of the same                        */
    uint64_t proc_max_ns;        /* 112: ns, maximum of the same                                */
    double input_rate_hz;        /* 120: Hz, measured input sample rate                         */
    uint32_t wec_id;             /* 128: WEC id                                                 */
    uint32_t filter_kind;        /* 132: WEC_FILTER_KIND_EKF (1) or WEC_FILTER_KIND_KF (2)      */
    uint32_t flags;              /* 136: WEC_STATUS_* bits                                      */
    uint32_t wait_mode;          /* 140: WEC_WAIT_MODE_*                                        */
    uint64_t sample_period_ns;   /* 144: ns, the sensor period the filters are made for         */
    WEC_CXX_TYPE_NAME(WEC_ESTIMATOR_STATUS_TYPE_NAME)
} WecEstimatorStatus;

/*
 * A command to one WEC's active power take-off, published by a controller on
 * "wec/{id}/pto/command"; the plant applies the newest valid one. Force reference =
 * force_n - damping_n_s_per_m * v - stiffness_n_per_m * z (the converter's own v and z),
 * limited to the force limit. Type name "wec::PtoCommand.v1", 64 bytes, alignment 8.
 */
typedef struct WecPtoCommand {
    uint64_t seq;                 /*  0: +1 per command of this controller                     */
    uint64_t source_seq;          /*  8: seq of the sensor sample it was computed from         */
    uint64_t sensor_send_time_ns; /* 16: ns, that sample's send_time_ns (CLOCK_MONOTONIC)      */
    uint64_t send_time_ns;        /* 24: ns, CLOCK_MONOTONIC when the controller sent it       */
    double force_n;               /* 32: N, force feed-forward on the buoy (positive up)       */
    double damping_n_s_per_m;     /* 40: N s/m, damping from the converter's velocity, >= 0    */
    double stiffness_n_per_m;     /* 48: N/m, stiffness from the converter's position          */
    uint32_t wec_id;              /* 56: WEC id the command is for                             */
    uint32_t _reserved;           /* 60: 0                                                     */
    WEC_CXX_TYPE_NAME(WEC_PTO_COMMAND_TYPE_NAME)
} WecPtoCommand;

/* Most horizons a WecExcitationForecast carries. */
#define WEC_FORECAST_MAX_HORIZONS 64u

/*
 * f_ex of one WEC predicted by one filter's excitation model at the horizons
 * j * horizon_step_s, j < horizon_count, after the sample seq, with the variance of each;
 * published on "wec/{id}/forecast/{ekf|kf}" every [forecast] every_samples estimates.
 * Entries from horizon_count on are 0. Type name "wec::ExcitationForecast.v1", 1080 bytes,
 * alignment 8.
 */
typedef struct WecExcitationForecast {
    uint64_t seq;                                   /*    0: seq of the sample it starts from */
    uint64_t sample_time_ns;                        /*    8: ns, that sample's instant (h = 0) */
    uint64_t sensor_send_time_ns;                   /*   16: ns, that sample's send_time_ns    */
    uint64_t send_time_ns;                          /*   24: ns, CLOCK_MONOTONIC at send       */
    double horizon_step_s;                          /*   32: s, spacing of the horizons        */
    double f_ex_n[WEC_FORECAST_MAX_HORIZONS];       /*   40: N, predicted f_ex per horizon     */
    double var_f_ex_n2[WEC_FORECAST_MAX_HORIZONS];  /*  552: N^2, variance per horizon         */
    uint32_t wec_id;                                /* 1064: WEC id                            */
    uint32_t filter_kind;                           /* 1068: WEC_FILTER_KIND_*                 */
    uint32_t horizon_count;                         /* 1072: horizons filled, 1..=64           */
    uint32_t flags;                                 /* 1076: the estimate's WEC_ESTIMATE_* bits */
    WEC_CXX_TYPE_NAME(WEC_EXCITATION_FORECAST_TYPE_NAME)
} WecExcitationForecast;

#undef WEC_CXX_TYPE_NAME

/* ------------------------------------------------------------------------------------------ */
/* Constants                                                                                  */
/* ------------------------------------------------------------------------------------------ */

/* WecSensorSample.flags */
#define WEC_SENSOR_Z_VALID 0x1u    /* z_m is a valid measurement    */
#define WEC_SENSOR_F_EM_VALID 0x2u /* f_em_n is a valid measurement */

/* WecEstimate.flags */
#define WEC_ESTIMATE_CONVERGING 0x01u      /* still converging (after start or reset)        */
#define WEC_ESTIMATE_GAP_FILLED 0x02u      /* samples were missing; predicted through them   */
#define WEC_ESTIMATE_SAMPLE_REJECTED 0x04u /* sample invalid: prediction only, no update     */
#define WEC_ESTIMATE_UPDATE_GATED 0x08u    /* NIS above the gate: prediction only            */
#define WEC_ESTIMATE_FILTER_RESET 0x10u    /* filter re-initialized at this sample           */
#define WEC_ESTIMATE_STALE_INPUT 0x20u     /* no sample for longer than the stale timeout    */

/* WecEstimatorStatus.flags */
#define WEC_STATUS_STALE_INPUT 0x1u   /* no sample for longer than the stale timeout         */
#define WEC_STATUS_CONVERGING 0x2u    /* the filter is still converging                      */
#define WEC_STATUS_RT_DEGRADED 0x4u   /* requested real-time setup could not be applied      */
#define WEC_STATUS_SHUTTING_DOWN 0x8u /* last heartbeat before the estimator exits           */

/* WecPlantTruth.flags */
#define WEC_TRUTH_PTO_ACTIVE 0x01u       /* the active converter drives the generator          */
#define WEC_TRUTH_PTO_FALLBACK 0x02u     /* no valid command: safe passive fallback damping    */
#define WEC_TRUTH_PTO_SATURATED 0x04u    /* the force reference is at the force limit          */
#define WEC_TRUTH_COMMAND_REJECTED 0x08u /* a command of this period was rejected              */
#define WEC_TRUTH_COMMAND_CLAMPED 0x10u  /* a command of this period was clamped to the limit  */
#define WEC_TRUTH_END_STOP 0x20u         /* |z| beyond the stroke limit: in the end stops      */

/* filter_kind */
#define WEC_FILTER_KIND_EKF 1u /* extended Kalman filter, service suffix "ekf" */
#define WEC_FILTER_KIND_KF 2u  /* linear Kalman filter, service suffix "kf"    */

/* WecEstimatorStatus.wait_mode */
#define WEC_WAIT_MODE_EVENT 1u      /* blocks on iceoryx2 events (WaitSet)           */
#define WEC_WAIT_MODE_BUSY_POLL 2u  /* busy-polls its subscribers                    */
#define WEC_WAIT_MODE_PREDICTIVE 3u /* sleeps until the next sample is due, then polls */

/*
 * Quality of service our processes request (wec-transport TopicSpec). A client that may CREATE
 * a service (open_or_create before any of our processes started) must create it with at least
 * these values, or our processes fail to open it; safe overflow must be equal. A client that only
 * opens existing services may use iceoryx2's defaults.
 */
#define WEC_QOS_MAX_PUBLISHERS 2u                 /* also the event service's max_notifiers */
#define WEC_QOS_MAX_SUBSCRIBERS 16u               /* also the event service's max_listeners */
#define WEC_QOS_MAX_NODES 32u                     /* both services                          */
#define WEC_QOS_STREAM_SUBSCRIBER_MAX_BUFFER_SIZE 4096u /* sensors, truth, estimate         */
#define WEC_QOS_HEARTBEAT_SUBSCRIBER_MAX_BUFFER_SIZE 64u /* status                           */
#define WEC_QOS_SUBSCRIBER_MAX_BORROWED_SAMPLES 2u
#define WEC_QOS_HISTORY_SIZE 0u
#define WEC_QOS_ENABLE_SAFE_OVERFLOW 1
/* The event id the publishers notify after every sample. */
#define WEC_EVENT_ID_SAMPLE 0u

/* The default deployment prefix (iceoryx2 config global.prefix) of our binaries' --prefix. */
#define WEC_DEFAULT_PREFIX "wec_"

/* ------------------------------------------------------------------------------------------ */
/* Service names                                                                              */
/* ------------------------------------------------------------------------------------------ */

/* Longest service name these functions produce, with the terminating NUL. */
#define WEC_SERVICE_NAME_MAX 32u

/* "ekf" for WEC_FILTER_KIND_EKF, "kf" for WEC_FILTER_KIND_KF, NULL otherwise. */
static inline const char *wec_filter_kind_str(uint32_t filter_kind) {
    return filter_kind == WEC_FILTER_KIND_EKF ? "ekf"
           : filter_kind == WEC_FILTER_KIND_KF ? "kf"
                                               : NULL;
}

/* The functions below write the NUL-terminated service name into buf (at most len bytes) and
 * return what snprintf returns (the name's length; negative on error, >= len if truncated). */

/* "wec/{id}/sensors", payload WecSensorSample */
static inline int wec_sensors_service(char *buf, size_t len, uint32_t wec_id) {
    return snprintf(buf, len, "wec/%lu/sensors", (unsigned long)wec_id);
}

/* "wec/{id}/truth", payload WecPlantTruth */
static inline int wec_truth_service(char *buf, size_t len, uint32_t wec_id) {
    return snprintf(buf, len, "wec/%lu/truth", (unsigned long)wec_id);
}

/* "wec/{id}/estimate/{ekf|kf}", payload WecEstimate; -1 for an unknown filter kind */
static inline int wec_estimate_service(char *buf, size_t len, uint32_t wec_id,
                                       uint32_t filter_kind) {
    const char *kind = wec_filter_kind_str(filter_kind);
    if (kind == NULL) {
        return -1;
    }
    return snprintf(buf, len, "wec/%lu/estimate/%s", (unsigned long)wec_id, kind);
}

/* "wec/{id}/status/{ekf|kf}", payload WecEstimatorStatus; -1 for an unknown filter kind */
static inline int wec_status_service(char *buf, size_t len, uint32_t wec_id,
                                     uint32_t filter_kind) {
    const char *kind = wec_filter_kind_str(filter_kind);
    if (kind == NULL) {
        return -1;
    }
    return snprintf(buf, len, "wec/%lu/status/%s", (unsigned long)wec_id, kind);
}

/* "wec/{id}/forecast/{ekf|kf}", payload WecExcitationForecast; -1 for an unknown filter kind */
static inline int wec_forecast_service(char *buf, size_t len, uint32_t wec_id,
                                       uint32_t filter_kind) {
    const char *kind = wec_filter_kind_str(filter_kind);
    if (kind == NULL) {
        return -1;
    }
    return snprintf(buf, len, "wec/%lu/forecast/%s", (unsigned long)wec_id, kind);
}

/* "wec/{id}/pto/command", payload WecPtoCommand */
static inline int wec_pto_command_service(char *buf, size_t len, uint32_t wec_id) {
    return snprintf(buf, len, "wec/%lu/pto/command", (unsigned long)wec_id);
}

/* ------------------------------------------------------------------------------------------ */
/* Compile-time layout checks (the Rust test checks every field offset too)                   */
/* ------------------------------------------------------------------------------------------ */

#ifdef __cplusplus
#define WEC_STATIC_ASSERT(cond, msg) static_assert(cond, msg)
#define WEC_ALIGNOF(t) alignof(t)
#else
#define WEC_STATIC_ASSERT(cond, msg) _Static_assert(cond, msg)
#define WEC_ALIGNOF(t) _Alignof(t)
#endif

WEC_STATIC_ASSERT(sizeof(double) == 8, "double must be IEEE-754 binary64");
WEC_STATIC_ASSERT(sizeof(WecSensorSample) == 48, "WecSensorSample must be 48 bytes");
WEC_STATIC_ASSERT(WEC_ALIGNOF(WecSensorSample) == 8, "WecSensorSample must be 8-aligned");
WEC_STATIC_ASSERT(offsetof(WecSensorSample, flags) == 44, "WecSensorSample layout");
WEC_STATIC_ASSERT(sizeof(WecEstimate) == 120, "WecEstimate must be 120 bytes");
WEC_STATIC_ASSERT(WEC_ALIGNOF(WecEstimate) == 8, "WecEstimate must be 8-aligned");
WEC_STATIC_ASSERT(offsetof(WecEstimate, f_ex_n) == 40, "WecEstimate layout");
WEC_STATIC_ASSERT(offsetof(WecEstimate, wec_id) == 104, "WecEstimate layout");
WEC_STATIC_ASSERT(sizeof(WecPlantTruth) == 80, "WecPlantTruth must be 80 bytes");
WEC_STATIC_ASSERT(WEC_ALIGNOF(WecPlantTruth) == 8, "WecPlantTruth must be 8-aligned");
WEC_STATIC_ASSERT(offsetof(WecPlantTruth, wec_id) == 72, "WecPlantTruth layout");
WEC_STATIC_ASSERT(sizeof(WecEstimatorStatus) == 152, "WecEstimatorStatus must be 152 bytes");
WEC_STATIC_ASSERT(WEC_ALIGNOF(WecEstimatorStatus) == 8, "WecEstimatorStatus must be 8-aligned");
WEC_STATIC_ASSERT(offsetof(WecEstimatorStatus, input_rate_hz) == 120, "WecEstimatorStatus layout");
WEC_STATIC_ASSERT(sizeof(WecPtoCommand) == 64, "WecPtoCommand must be 64 bytes");
WEC_STATIC_ASSERT(WEC_ALIGNOF(WecPtoCommand) == 8, "WecPtoCommand must be 8-aligned");
WEC_STATIC_ASSERT(offsetof(WecPtoCommand, wec_id) == 56, "WecPtoCommand layout");
WEC_STATIC_ASSERT(sizeof(WecExcitationForecast) == 1080, "WecExcitationForecast must be 1080 bytes");
WEC_STATIC_ASSERT(WEC_ALIGNOF(WecExcitationForecast) == 8, "WecExcitationForecast must be 8-aligned");
WEC_STATIC_ASSERT(offsetof(WecExcitationForecast, wec_id) == 1064, "WecExcitationForecast layout");

#undef WEC_STATIC_ASSERT
#undef WEC_ALIGNOF

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* WEC_MESSAGES_H */
