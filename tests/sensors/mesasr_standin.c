/* A stand-in for MESA Imaging's libMesaSR (the SR4000 driver library), built by the tests with
 * gcc so that navaid's ctypes binding runs for real. It implements the functions the binding
 * uses, with the signatures of MESA's libMesaSR.h/definesSR.h, and serves fixed frames:
 *
 *   a wall facing the camera at Z = 2.0 + 0.25·(frame mod 4) m, seen through a pinhole
 *   (f = 220 px, centre (87.5, 71.5)); column 0 unmeasured (all zero); MESA's axes: X left, Y up;
 *   amplitude = 1000 + 10·row + column; confidence 0xffff except rows 10–19 × columns 20–29 (1000).
 *
 * Environment knobs for failure tests: MESASR_STANDIN_NO_USB (SR_OpenUSB finds no camera),
 * MESASR_STANDIN_FAIL_AFTER=N (SR_Acquire fails from the N+1-th call: "unplugged").
 * SR_OpenETH only finds a camera at 192.168.1.42.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define ROWS 144
#define COLS 176
#define F_PX 220.0f
#define CX 87.5f
#define CY 71.5f

typedef unsigned short WORD;
typedef struct {
    int mode, modulation, frames;
    unsigned char integration;
    unsigned short distance[ROWS * COLS], amplitude[ROWS * COLS], confidence[ROWS * COLS];
    float x[ROWS * COLS], y[ROWS * COLS], z[ROWS * COLS];
} Camera;
typedef Camera *SRCAM;

#pragma pack(push, 4)
typedef struct { int imgType; int dataType; void *data; WORD width; WORD height; } ImgEntry;
#pragma pack(pop)

static ImgEntry entries[3];

static SRCAM new_camera(void) {
    Camera *cam = calloc(1, sizeof(Camera));
    cam->modulation = 1; /* MF_30MHz */
    return cam;
}

int SR_OpenUSB(SRCAM *srCam, unsigned int serialNumber) {
    (void)serialNumber;
    if (getenv("MESASR_STANDIN_NO_USB")) { *srCam = NULL; return -1; }
    *srCam = new_camera();
    return 1;
}

int SR_OpenETH(SRCAM *srCam, const char *addr) {
    if (strcmp(addr, "192.168.1.42") != 0) { *srCam = NULL; return -1; }
    *srCam = new_camera();
    return 1;
}

int SR_Close(SRCAM cam) { free(cam); return 0; }
int SR_SetMode(SRCAM cam, int mode) { cam->mode = mode; return 0; }
int SR_GetMode(SRCAM cam) { return cam->mode; }
int SR_SetModulationFrequency(SRCAM cam, int f) { if (f < 0 || f > 11) return -1; cam->modulation = f; return 0; }
int SR_GetModulationFrequency(SRCAM cam) { return cam->modulation; }
int SR_SetIntegrationTime(SRCAM cam, unsigned char t) { cam->integration = t; return 0; }
unsigned char SR_GetIntegrationTime(SRCAM cam) { return cam->integration; }
unsigned int SR_GetRows(SRCAM cam) { (void)cam; return ROWS; }
unsigned int SR_GetCols(SRCAM cam) { (void)cam; return COLS; }

int SR_Acquire(SRCAM cam) {
    const char *fail = getenv("MESASR_STANDIN_FAIL_AFTER");
    if (fail && cam->frames >= atoi(fail)) return -8;
    float wall = 2.0f + 0.25f * (float)(cam->frames % 4);
    for (int r = 0; r < ROWS; r++) {
        for (int c = 0; c < COLS; c++) {
            int i = r * COLS + c;
            float z = (c == 0) ? 0.0f : wall;
            float x = -((float)c - CX) / F_PX * z, y = -((float)r - CY) / F_PX * z;
            cam->x[i] = x; cam->y[i] = y; cam->z[i] = z;
            cam->distance[i] = (unsigned short)fminf(65535.0f, sqrtf(x * x + y * y + z * z) / 5.0f * 65535.0f);
            cam->amplitude[i] = (unsigned short)(1000 + 10 * r + c);
            cam->confidence[i] = (r >= 10 && r < 20 && c >= 20 && c < 30) ? 1000 : 0xffff;
        }
    }
    cam->frames++;
    return (int)(3 * sizeof(cam->distance));
}

int SR_GetImageList(SRCAM cam, ImgEntry **list) {
    void *data[3] = {cam->distance, cam->amplitude, cam->confidence};
    int types[3] = {0 /* IT_DISTANCE */, 1 /* IT_AMPLITUDE */, 8 /* IT_CONF_MAP */};
    int n = (cam->mode & 0x0100) ? 3 : 2; /* the confidence map needs AM_CONF_MAP */
    for (int k = 0; k < n; k++) {
        entries[k].imgType = types[k];
        entries[k].dataType = 3; /* DT_USHORT */
        entries[k].data = data[k];
        entries[k].width = COLS;
        entries[k].height = ROWS;
    }
    *list = entries;
    return n;
}

void *SR_GetImage(SRCAM cam, unsigned char idx) {
    void *data[3] = {cam->distance, cam->amplitude, cam->confidence};
    return idx < 3 ? data[idx] : NULL;
}

int SR_CoordTrfFlt(SRCAM cam, float *x, float *y, float *z, int pitchX, int pitchY, int pitchZ) {
    for (int i = 0; i < ROWS * COLS; i++) {
        *(float *)((char *)x + (size_t)i * pitchX) = cam->x[i];
        *(float *)((char *)y + (size_t)i * pitchY) = cam->y[i];
        *(float *)((char *)z + (size_t)i * pitchZ) = cam->z[i];
    }
    return 0;
}
