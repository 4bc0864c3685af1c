//! The one place where a call meets its backend: [`dispatch!`] turns an aggregate's list of
//! signatures into functions on a [`crate::Conn`] that hand the connection to the function of the
//! same name in [`crate::sqlite`] or [`crate::postgres`].

/// For each `async fn name(args) -> Ret;` of aggregate `$aggregate`, a function
/// `name(conn: &mut Conn, args) -> Ret` calling `sqlite::$aggregate::name` or
/// `postgres::$aggregate::name` with the connection of `conn`'s backend.
macro_rules! dispatch {
    ($aggregate:ident;
     $($(#[$attr:meta])* $vis:vis async fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty;)*
    ) => {
        $(
            $(#[$attr])*
            $vis async fn $name(conn: &mut $crate::Conn, $($arg: $ty),*) -> $ret {
                match conn.backend() {
                    $crate::Backend::Sqlite(c) => {
                        $crate::sqlite::$aggregate::$name(c, $($arg),*).await
                    }
                    $crate::Backend::Postgres(c) => {
                        $crate::postgres::$aggregate::$name(c, $($arg),*).await
                    }
                }
            }
        )*
    };
}

pub(crate) use dispatch;
