# Builds the C controller example against libwec_client from this repository's cargo build.
#
#   cargo build --release -p wec-client     # the library, its header and wec_client.pc
#   make -C examples/c                      # ./controller, statically linked (no .so needed)
#   make -C examples/c shared               # ./controller-shared, against libwec_client.so
#
# PROFILE=debug for a debug build of the library; WEC_CLIENT_DIR=... for an installed copy
# laid out like the build tree (lib*.a/.so, include/, pkgconfig/), e.g. from install.sh
# (then WEC_CLIENT_LIBDIR=$(WEC_CLIENT_DIR)/lib).

ROOT            ?= ../..
PROFILE         ?= release
WEC_CLIENT_DIR  ?= $(ROOT)/target/$(PROFILE)
WEC_CLIENT_LIBDIR ?= $(WEC_CLIENT_DIR)
WEC_CLIENT_INCDIR ?= $(WEC_CLIENT_DIR)/include
CC              ?= cc
CFLAGS          ?= -O2 -g -Wall -Wextra -std=c11
# The system libraries the static library needs (Libs.private of wec_client.pc).
LIBS_PRIVATE    ?= -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc

all: controller

controller: controller.c $(WEC_CLIENT_LIBDIR)/libwec_client.a $(WEC_CLIENT_INCDIR)/wec_client.h
	$(CC) $(CFLAGS) -I$(WEC_CLIENT_INCDIR) -o $@ controller.c \
	    $(WEC_CLIENT_LIBDIR)/libwec_client.a $(LIBS_PRIVATE)

shared: controller-shared

controller-shared: controller.c $(WEC_CLIENT_LIBDIR)/libwec_client.so $(WEC_CLIENT_INCDIR)/wec_client.h
	$(CC) $(CFLAGS) -I$(WEC_CLIENT_INCDIR) -o $@ controller.c \
	    -L$(WEC_CLIENT_LIBDIR) -lwec_client -lm -Wl,-rpath,$(abspath $(WEC_CLIENT_LIBDIR))

$(WEC_CLIENT_LIBDIR)/libwec_client.a $(WEC_CLIENT_LIBDIR)/libwec_client.so $(WEC_CLIENT_INCDIR)/wec_client.h:
	@echo "missing $@: run 'cargo build --release -p wec-client' in $(ROOT) first" >&2; exit 1

clean:
	rm -f controller controller-shared

.PHONY: all shared clean
