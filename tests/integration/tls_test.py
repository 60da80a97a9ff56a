#!/usr/bin/env python3
"""TLS (issue 7): xinsd with --tls-cert/--tls-key serves gRPC and HTTPS with a certificate the
test generates (the openssl binary), and nothing in the clear; bad TLS flags are clear start-up
errors.

    tls_test.py --xinsd build/bin/xinsd --proto-dir proto
"""
import os
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402


def make_certificate(directory, name="localhost"):
    """A self-signed certificate for localhost and 127.0.0.1: (cert path, key path)."""
    cert, key = os.path.join(directory, "cert.pem"), os.path.join(directory, "key.pem")
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2",
                    "-subj", f"/CN={name}", "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1",
                    "-keyout", key, "-out", cert], check=True, capture_output=True, timeout=60)
    return cert, key


class TlsTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "tls_test_"

    def start_xinsd(self):
        self.cert, self.key = make_certificate(self.dir)
        return base.Xinsd(self.dir, extra=["--tls-cert", self.cert, "--tls-key", self.key]).start()

    def connect(self):
        with open(self.cert, "rb") as f:
            self.ca = f.read()
        self.channel = self.grpc.secure_channel(
            self.server.grpc, self.grpc.ssl_channel_credentials(root_certificates=self.ca),
            options=(("grpc.ssl_target_name_override", "localhost"),))
        self.admin = base.pb["admin_pb2_grpc"].MapAdminStub(self.channel)
        self.locator = base.pb["locator_pb2_grpc"].LocatorStub(self.channel)

    def https_url(self, path):
        return self.server.http.replace("http://127.0.0.1", "https://localhost") + path

    def curl(self, *args):
        r = subprocess.run(["curl", "-sS", "-o", "-", "-w", "\n%{http_code}"] + list(args),
                           capture_output=True, text=True, timeout=30)
        body, _, code = r.stdout.rpartition("\n")
        return r.returncode, code, body

    def test_grpc_over_tls_with_the_admin_token(self):
        self.assertIn('"tls":"on"', self.server.log())
        a = base.pb["admin_pb2"]
        self.create_venue("mall", publish=True)
        venues = self.admin.ListVenues(a.ListVenuesRequest(), metadata=self.auth(), timeout=10)
        self.assertEqual([v.id for v in venues.venues], ["mall"])
        with self.assertRaises(self.grpc.RpcError) as e:
            self.admin.ListVenues(a.ListVenuesRequest(), timeout=10)
        self.assertEqual(e.exception.code(), self.grpc.StatusCode.UNAUTHENTICATED)

    def test_grpc_in_the_clear_gets_nothing(self):
        a = base.pb["admin_pb2"]
        plain = self.grpc.insecure_channel(self.server.grpc)
        stub = base.pb["admin_pb2_grpc"].MapAdminStub(plain)
        with self.assertRaises(self.grpc.RpcError) as e:
            stub.ListVenues(a.ListVenuesRequest(), metadata=self.auth(), timeout=5)
        self.assertEqual(e.exception.code(), self.grpc.StatusCode.UNAVAILABLE)
        plain.close()

    def tool(self, name, *args):
        path = os.path.join(os.path.dirname(os.path.abspath(base.ARGS.xinsd)), name)
        return subprocess.run([path] + list(args), capture_output=True, text=True, timeout=60)

    def test_the_tools_connect_with_tls_ca(self):
        token_file = os.path.join(self.dir, "token")
        r = self.tool("xins-survey", "--server", self.server.grpc, "--token-file", token_file,
                      "--tls-ca", self.cert, "create-venue", "plaza", "The Plaza")
        self.assertEqual(r.returncode, 0, r.stderr)
        r = self.tool("xins-survey", "--server", self.server.grpc, "--token-file", token_file,
                      "--tls-ca", self.cert, "list")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("plaza", r.stdout)
        # Without --tls-ca the tool talks plain gRPC to a TLS port: UNAVAILABLE, exit 1.
        r = self.tool("xins-survey", "--server", self.server.grpc, "--token-file", token_file,
                      "list")
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertIn("UNAVAILABLE", r.stderr)
        r = self.tool("xins-survey", "--server", self.server.grpc, "--token-file", token_file,
                      "--tls-ca", os.path.join(self.dir, "absent.pem"), "list")
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("absent.pem", r.stderr)
        r = self.tool("xins-replay", "--server", self.server.grpc, "--venue", "plaza",
                      "--tls-ca", os.path.join(self.dir, "absent.pem"), "no-trace.txt")
        self.assertEqual(r.returncode, 2)
        self.assertIn("absent.pem", r.stderr)

    def test_https_with_the_certificate_and_nothing_in_the_clear(self):
        rc, code, body = self.curl("--cacert", self.cert, self.https_url("/healthz"))
        self.assertEqual((rc, code), (0, "200"), body)
        rc, code, body = self.curl("--cacert", self.cert, "-H", f"authorization: Bearer {self.token}",
                                   self.https_url("/v1/venues"))
        self.assertEqual((rc, code), (0, "200"), body)
        # Without the certificate the client refuses the server (curl exit 60: peer certificate).
        rc, _, _ = self.curl(self.https_url("/healthz"))
        self.assertEqual(rc, 60)
        # Plain HTTP on the TLS port: no answer (curl exit 52, empty reply) and the server
        # goes on.
        rc, _, _ = self.curl(self.server.http + "/healthz")
        self.assertEqual(rc, 52)
        rc, code, _ = self.curl("--cacert", self.cert, self.https_url("/healthz"))
        self.assertEqual((rc, code), (0, "200"))


class TlsStartupTest(unittest.TestCase):
    def setUp(self):
        import tempfile
        self.dir = tempfile.mkdtemp(prefix="tls_startup_")
        with open(os.path.join(self.dir, "token"), "w") as f:
            f.write("startup-token-0123456789\n")
        self.cert, self.key = make_certificate(self.dir)

    def tearDown(self):
        import shutil
        shutil.rmtree(self.dir, ignore_errors=True)

    def run_xinsd(self, *flags):
        s = base.Xinsd(self.dir, extra=list(flags)).start(expect_ready=False)
        s.proc.wait(timeout=30)
        return s.proc.returncode, s.log()

    def test_a_certificate_without_its_key_is_refused(self):
        code, log = self.run_xinsd("--tls-cert", self.cert)
        self.assertEqual(code, 2, log)
        self.assertIn("--tls-key", log)

    def test_a_missing_key_file_is_named(self):
        code, log = self.run_xinsd("--tls-cert", self.cert, "--tls-key", self.dir + "/absent.pem")
        self.assertNotEqual(code, 0)
        self.assertIn("absent.pem", log)

    def test_a_key_of_another_certificate_is_refused(self):
        other = os.path.join(self.dir, "other")
        os.makedirs(other)
        _, other_key = make_certificate(other)
        code, log = self.run_xinsd("--tls-cert", self.cert, "--tls-key", other_key)
        self.assertNotEqual(code, 0)
        self.assertIn("TLS key", log)

    def test_a_file_that_is_not_pem_is_refused(self):
        junk = os.path.join(self.dir, "junk.pem")
        with open(junk, "w") as f:
            f.write("not a certificate\n")
        code, log = self.run_xinsd("--tls-cert", junk, "--tls-key", self.key)
        self.assertNotEqual(code, 0)
        self.assertIn("TLS certificate", log)


if __name__ == "__main__":
    base.main()
