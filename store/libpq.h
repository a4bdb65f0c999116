#pragma once

// PostgreSQL's client library (libpq), loaded the first time a PostgreSQL database is opened
// rather than when the program starts: with its Kerberos, LDAP and TLS libraries it costs every
// efase command some 5 MB and a few milliseconds, and most commands never use it. Internal to
// store/postgres_connection.cc.

#include <libpq-fe.h>

#include "base/status.h"

namespace efase::store::internal {

// The libpq functions the PostgreSQL engine calls, by their own names.
struct Libpq {
  decltype(&::PQclear) PQclear;
  decltype(&::PQcmdTuples) PQcmdTuples;
  decltype(&::PQconnectdb) PQconnectdb;
  decltype(&::PQconsumeInput) PQconsumeInput;
  decltype(&::PQerrorMessage) PQerrorMessage;
  decltype(&::PQexec) PQexec;
  decltype(&::PQexecPrepared) PQexecPrepared;
  decltype(&::PQfinish) PQfinish;
  decltype(&::PQfreemem) PQfreemem;
  decltype(&::PQftype) PQftype;
  decltype(&::PQgetisnull) PQgetisnull;
  decltype(&::PQgetlength) PQgetlength;
  decltype(&::PQgetvalue) PQgetvalue;
  decltype(&::PQnotifies) PQnotifies;
  decltype(&::PQntuples) PQntuples;
  decltype(&::PQprepare) PQprepare;
  decltype(&::PQreset) PQreset;
  decltype(&::PQresultErrorMessage) PQresultErrorMessage;
  decltype(&::PQresultStatus) PQresultStatus;
  decltype(&::PQsocket) PQsocket;
  decltype(&::PQstatus) PQstatus;
  decltype(&::PQtransactionStatus) PQtransactionStatus;
};

// The library, loaded on first use (once per process; later calls are free). Errors: libpq is
// not installed, or lacks a function.
Result<const Libpq*> LoadLibpq();

// The loaded library; only after LoadLibpq succeeded.
const Libpq& Pq();

}  // namespace efase::store::internal
