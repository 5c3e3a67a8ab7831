/* The learner's store, once for the learner FMU, which writes and reads it,
 * and for pyilc, which reads it (pyilc.export.learner_store, through a
 * native module): its state file and the roll-forward of a commit.
 *
 * The state file (learner.txt) is the marker line, then
 *     configuration_sha256 <the learner's configuration hash>
 *     trials <the trials the store holds, 1 .. STORE_MAX_TRIALS>
 *     cos_beta <cos b the next trial applies>
 *     stopped diverged            (only once the learning has stopped)
 *     gain <name> <value>         (one line per gain parameter)
 * numbers as %.17g writes them. store_write_state writes it;
 * store_parse_state reads what a text holds of it (store_state_whole: all
 * of it); store_next_gain reads its gain lines one by one.
 * store_check_history: the store's history.csv is the learner's header and
 * then one whole row per trial, as many as the state file counts.
 *
 * A trial is committed by writing its files into pending/, renaming that
 * folder commit/, and moving each file of commit/ into the store (rename);
 * store_roll_forward finishes such a commit and removes a pending/ folder a
 * simulation did not commit, so that a store is always one trial or the
 * next, never a mix. POSIX; the folder's path at most STORE_PATH_LEN - 64
 * bytes. */
#ifndef ILC_STORE_H
#define ILC_STORE_H

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define STORE_MAX_TRIALS 1000000000L /* a store's trial count, at most */
#define STORE_PATH_LEN (4096 + 64)   /* a store's folder, a slash, a subfolder and a file name */
#define STORE_SHA_LEN 128

typedef struct {
    int marked;                /* the text starts with the marker line */
    char sha[STORE_SHA_LEN];   /* configuration_sha256 ("" when absent) */
    long trials;               /* -1 when absent or not 1 .. STORE_MAX_TRIALS */
    double cos_beta;           /* NaN when absent */
    int stopped;               /* a stopped line is there */
    long gains_at;             /* the offset of the first gain line, -1 when none */
} StoreState;

/* The trial count at text: decimal digits up to the end of the line, 1 to STORE_MAX_TRIALS; -1 otherwise. */
static inline long store_parse_count(const char *text)
{
    long n = 0;
    const char *c = text;
    if (!isdigit((unsigned char)*c)) return -1;
    for (; isdigit((unsigned char)*c); c++) {
        if (n > STORE_MAX_TRIALS / 10) return -1;
        n = 10 * n + (*c - '0');
    }
    return (*c == '\n' && n >= 1 && n <= STORE_MAX_TRIALS) ? n : -1;
}

/* What the text of a state file holds; first_line is the marker with its end of line. */
static inline void store_parse_state(const char *text, const char *first_line, StoreState *state)
{
    const char *sha_at = strstr(text, "\nconfiguration_sha256 "), *trials_at = strstr(text, "\ntrials "),
               *cos_at = strstr(text, "\ncos_beta "), *gains_at = strstr(text, "\ngain ");
    state->marked = strncmp(text, first_line, strlen(first_line)) == 0;
    state->sha[0] = '\0';
    if (sha_at) sscanf(sha_at + 22, "%127s", state->sha);
    state->trials = trials_at ? store_parse_count(trials_at + 8) : -1;
    state->cos_beta = cos_at ? strtod(cos_at + 10, NULL) : NAN;
    state->stopped = strstr(text, "\nstopped ") != NULL;
    state->gains_at = gains_at ? (long)(gains_at + 1 - text) : -1;
}

/* Whether the state has every line a store needs: the marker, a hash, a trial count and a finite cos b. */
static inline int store_state_whole(const StoreState *state)
{
    return state->marked && state->sha[0] && state->trials >= 0 && isfinite(state->cos_beta);
}

/* The gain line at text + at ("gain <name> <value>\n"): its name (at most name_len - 1 bytes) and value; the
 * offset of the line after it, or -1 when the line is not a whole gain line. */
static inline long store_next_gain(const char *text, long at, char *name, size_t name_len, double *value)
{
    const char *line = text + at, *end = strchr(line, '\n');
    if (strncmp(line, "gain ", 5) != 0 || !end) return -1;
    const char *start = line + 5, *space = memchr(start, ' ', (size_t)(end - start));
    if (!space || space == start || (size_t)(space - start) >= name_len) return -1;
    memcpy(name, start, (size_t)(space - start));
    name[space - start] = '\0';
    char *after;
    *value = strtod(space + 1, &after);
    if (after == space + 1 || after != end) return -1;
    return (long)(end + 1 - text);
}

/* The text of the store's history.csv against the learner's header (with its end of line) and the state file's
 * trial count: NULL when it is the header, then whole rows each starting with its trial's index ("i,"), 0, 1, 2,
 * ... up to at most trials + 1 of them (*rows of them: as many as trials for a whole history); else what is wrong,
 * at row *rows. */
static inline const char *store_check_history(const char *text, const char *header, long trials, long *rows)
{
    size_t length = strlen(header);
    *rows = 0;
    if (strncmp(text, header, length) != 0) return "its header is not the learner's";
    for (const char *line = text + length; *line && *rows <= trials;) {
        const char *end = strchr(line, '\n');
        char *after;
        long index = strtol(line, &after, 10);
        if (!end) return "its last row is torn (no end of line)";
        if (after == line || *after != ',' || index != *rows) return "the row is not the next trial's";
        line = end + 1;
        (*rows)++;
    }
    return NULL;
}

/* The state file's text into f: the marker (first_line, with its end of line), then the lines above; gains is
 * the gain lines, each with its end of line. */
static inline void store_write_state(FILE *f, const char *first_line, const char *sha, long trials, double cos_beta,
                                     int stopped, const char *gains)
{
    fprintf(f, "%sconfiguration_sha256 %s\ntrials %ld\ncos_beta %.17g\n%s%s", first_line, sha, trials, cos_beta,
            stopped ? "stopped diverged\n" : "", gains);
}

/* store/folder/name (folder "" for the store itself) */
static inline void store_file_path(const char *store, const char *folder, const char *name, char *path)
{
    if (folder[0]) snprintf(path, STORE_PATH_LEN, "%s/%s/%s", store, folder, name);
    else snprintf(path, STORE_PATH_LEN, "%s/%s", store, name);
}

/* The folder store/folder and the store's files in it (names, count of them) removed. */
static inline void store_remove_folder(const char *store, const char *folder, const char *const *names, int count)
{
    char path[STORE_PATH_LEN];
    for (int i = 0; i < count; i++) {
        store_file_path(store, folder, names[i], path);
        unlink(path);
    }
    store_file_path(store, "", folder, path);
    rmdir(path);
}

/* A commit the last simulation made and did not move into place finished, a pending one it did not commit
 * removed; 0, or 1 with the reason in msg. */
static inline int store_roll_forward(const char *store, const char *const *names, int count, char *msg,
                                     size_t msg_len)
{
    char commit[STORE_PATH_LEN], pending[STORE_PATH_LEN], from[STORE_PATH_LEN], to[STORE_PATH_LEN];
    struct stat st;
    store_file_path(store, "", "commit", commit);
    store_file_path(store, "", "pending", pending);
    if (stat(commit, &st) == 0) {
        for (int i = 0; i < count; i++) {
            store_file_path(store, "commit", names[i], from);
            store_file_path(store, "", names[i], to);
            if (stat(from, &st) == 0 && rename(from, to) != 0) {
                snprintf(msg, msg_len, "store %s: cannot finish its last commit (%s: %s)", store, names[i],
                         strerror(errno));
                return 1;
            }
        }
        rmdir(commit);
    }
    if (stat(pending, &st) == 0) store_remove_folder(store, "pending", names, count);
    return 0;
}

#endif
