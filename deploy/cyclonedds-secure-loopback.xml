<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS 0.10 configuration for one machine WITH DDS Security: the
     settings of cyclonedds-loopback.xml (loopback only, no multicast, unicast
     discovery to 127.0.0.1) plus the <Security> section. Each process says
     who it is through the environment (Cyclone expands ${VAR} and
     ${VAR:-default} in this file):
       GAZE_SECURITY_DIR  the PKI made by deploy/security/make-pki.sh
                          (default /etc/gaze/security)
       GAZE_IDENTITY      the identity folder in it: vision_gateway,
                          gaze_controller, servo_gateway, gaze_monitor, ...
     deploy/launch.sh sets both with its option "secure"; docs/SECURITY.md explains the profile.
     The plugins are those of Debian's libddsc0debian (not on the library
     path, hence the absolute paths). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <!-- up to 30 participants on this machine (services, standby, tests, tools) -->
      <MaxAutoParticipantIndex>30</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Security>
      <Authentication>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_auth.so"
                 initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
        <IdentityCA>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/identity_ca.pem</IdentityCA>
        <IdentityCertificate>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/${GAZE_IDENTITY:-GAZE_IDENTITY_not_set}/cert.pem</IdentityCertificate>
        <PrivateKey>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/${GAZE_IDENTITY:-GAZE_IDENTITY_not_set}/key.pem</PrivateKey>
      </Authentication>
      <AccessControl>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_ac.so"
                 initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
        <PermissionsCA>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/permissions_ca.pem</PermissionsCA>
        <Governance>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/governance.p7s</Governance>
        <Permissions>file:${GAZE_SECURITY_DIR:-/etc/gaze/security}/${GAZE_IDENTITY:-GAZE_IDENTITY_not_set}/permissions.p7s</Permissions>
      </AccessControl>
      <Cryptographic>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_crypto.so"
                 initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
      </Cryptographic>
    </Security>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
